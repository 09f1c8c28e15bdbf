"""The interface files keep their documentation: a header paragraph, and on every field and
constant a comment that ends with its unit in brackets. Names follow the rosidl rules."""

from pathlib import Path
import re

import pytest

from conftest import ROOT

IFACE_DIR = ROOT / 'ros_ws/src/ttcx_msgs'
FILES = sorted(IFACE_DIR.glob('msg/*.msg')) + sorted(IFACE_DIR.glob('srv/*.srv'))
UNITS = {'veh/h', 'm/s', 's', 'm', 'veh', '1', 'index', 'step', 'lanes', 'count', '-'}
NUMERIC = re.compile(r'(float32|float64|u?int(8|16|32|64)|byte|char)(\[\d*\])?$')
LINE = re.compile(r'(?P<type>[\w/]+(\[\d*\]|\[<=\d+\])?)\s+(?P<name>\w+)(?P<const>\s*=\s*\S+)?'
                  r'(\s*#\s*(?P<comment>.*?))?\s*$')


def check_interface_text(text: str):
    """:return: a list of problems (empty when the file is well documented)."""
    problems = []
    lines = text.splitlines()
    if not lines or not lines[0].startswith('#') or len(lines[0].strip('# ')) < 10:
        problems.append('line 1: the file must open with a paragraph saying what it is for')
    for no, raw in enumerate(lines, 1):
        line = raw.strip()
        if not line or line.startswith('#') or line == '---':
            continue
        m = LINE.fullmatch(line)
        if not m:
            problems.append(f'line {no}: cannot parse {line!r}')
            continue
        ftype, name, const, comment = m['type'], m['name'], m['const'], m['comment'] or ''
        unit = re.search(r'\[([^\[\]]+)\]$', comment)
        if not comment or not unit:
            problems.append(f'line {no}: {name}: needs a comment ending in its unit, e.g. [veh/h]')
            continue
        if not comment[:unit.start()].strip():
            problems.append(f'line {no}: {name}: the comment must say what the field is')
        if unit.group(1) not in UNITS:
            problems.append(f'line {no}: {name}: unit [{unit.group(1)}] '
                            f'not one of {sorted(UNITS)}')
        if const:
            if not re.fullmatch(r'[A-Z][A-Z0-9_]*', name):
                problems.append(f'line {no}: constant {name} must be UPPER_CASE')
            continue
        if not re.fullmatch(r'[a-z][a-z0-9]*(_[a-z0-9]+)*', name):
            problems.append(f'line {no}: field {name} must be snake_case (no __, no trailing _)')
        if ftype.endswith(']') and not name.endswith('s'):
            problems.append(f'line {no}: array field {name} should have a plural name')
        if NUMERIC.match(ftype) and unit.group(1) == '-' and 'one of' not in comment:
            problems.append(f'line {no}: numeric field {name} needs a physical unit '
                            '(or "one of CONSTANT_*" for an enum)')
    return problems


def test_there_are_interface_files():
    assert len(FILES) >= 16


@pytest.mark.parametrize('path', FILES, ids=lambda p: p.name)
def test_interface_is_documented(path: Path):
    problems = check_interface_text(path.read_text())
    assert not problems, f'{path.name}:\n  ' + '\n  '.join(problems)


def test_the_check_catches_a_lost_unit_comment():
    good = (IFACE_DIR / 'msg/CameraObservation.msg').read_text()
    assert check_interface_text(good) == []
    lost_unit = good.replace('# flow per link over the interval [veh/h]', '# flow per link')
    assert any('volumes' in p for p in check_interface_text(lost_unit))
    no_comment = good.replace('  # length of the observed interval [s]', '')
    assert any('interval_s' in p for p in check_interface_text(no_comment))
    bad_unit = good.replace('[m/s]', '[mph]')
    assert any('speeds' in p and 'mph' in p for p in check_interface_text(bad_unit))
    bad_name = good.replace('float64 interval_s', 'float64 intervalS')
    assert any('snake_case' in p for p in check_interface_text(bad_name))


def test_every_field_in_the_files_is_in_the_generated_classes():
    """The generated Python classes carry exactly the fields the files declare."""
    import importlib
    for path in FILES:
        declared = [LINE.fullmatch(ln.strip())['name'] for ln in path.read_text().splitlines()
                    if ln.strip() and not ln.strip().startswith('#') and ln.strip() != '---'
                    and '=' not in ln.split('#')[0]]
        kind = path.parent.name
        mod = importlib.import_module(f'ttcx_msgs.{kind}')
        if kind == 'msg':
            fields = list(getattr(mod, path.stem).get_fields_and_field_types())
        else:
            srv = getattr(mod, path.stem)
            fields = list(srv.Request.get_fields_and_field_types()) + \
                list(srv.Response.get_fields_and_field_types())
        fields = [f for f in fields if f != 'structure_needs_at_least_one_member']
        assert fields == declared, path.name
