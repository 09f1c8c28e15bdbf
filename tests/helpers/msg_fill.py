"""Deterministic, non-default contents for any ROS message class (via rosidl introspection)."""

import importlib
import re

INT_RANGES = {'uint8': 255, 'byte': 255, 'char': 127, 'int8': 127, 'uint16': 65535,
              'int16': 32767, 'uint32': 2 ** 32 - 1, 'int32': 2 ** 31 - 1,
              'uint64': 2 ** 64 - 1, 'int64': 2 ** 63 - 1}


def message_class(type_name: str):
    """'ttcx_msgs/LinkState' -> class."""
    pkg, name = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), name)


def _value(ftype: str, k: int):
    m = re.fullmatch(r'sequence<(.+?)(?:, \d+)?>', ftype)
    if m:
        return [_value(m.group(1), k + j) for j in range(3)]
    if ftype in ('float', 'double', 'float32', 'float64'):
        # not exactly representable in decimal: float64 must survive the trip bit for bit
        return 0.1 + k / 3.0 if ftype in ('double', 'float64') else float(k) + 0.5
    if ftype in INT_RANGES:
        return min(INT_RANGES[ftype], 7 + k) if k % 2 else INT_RANGES[ftype] - k
    if ftype == 'boolean':
        return k % 2 == 0
    if ftype == 'octet':
        return bytes([k % 256])
    if ftype.startswith('string'):
        return f'v{k}-é'
    if '/' in ftype:
        return fill(message_class(ftype), k)
    raise ValueError(f'no filler for {ftype}')


def fill(cls, k: int = 1):
    msg = cls()
    for i, (name, ftype) in enumerate(cls.get_fields_and_field_types().items()):
        setattr(msg, name, _value(ftype, k + i))
    return msg
