"""DDS-Security guard (pure Python, no rclpy): never run unsecured when security was asked for.

The Fast DDS inside the PyPI ROS wheels is built without DDS-Security (``HAVE_SECURITY 0``):
with ``ROS_SECURITY_ENABLE=true`` the ``Enforce`` strategy fails deep inside rmw, and
``Permissive`` silently runs with no security at all. ``security_problem`` says, before anything
starts, why a secured run is impossible here; the launcher and every node refuse to start on it
(exit 2). With a Fast DDS that has the security plugins (a full ROS install, e.g. the secured
Docker image), or another rmw (which then enforces security itself), nothing is refused.

Detection: a Fast DDS built with security carries its builtin authentication plugin, whose
class id ``DDS:Auth:PKI-DH:1.0`` is a string in the library; a build without it does not.
"""

import glob
import os
from pathlib import Path
import sys
from typing import Iterable, List, Mapping, Optional

FASTDDS_RMWS = ('', 'rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp')
_MARKER = b'DDS:Auth:PKI-DH'


def fastdds_libraries(search: Iterable[str]) -> List[Path]:
    """Fast DDS shared libraries (``libfastrtps.so*`` of Jazzy, ``libfastdds.so*`` of newer)."""
    out = []
    for d in search:
        for pattern in ('libfastrtps.so*', 'libfastdds.so*'):
            out += [Path(p) for p in sorted(glob.glob(os.path.join(d, pattern)))]
    return [p for p in out if p.is_file() and not p.is_symlink()]


def has_security_plugins(lib: Path, chunk: int = 1 << 22) -> bool:
    """True when the library carries the DDS-Security builtin plugins."""
    with open(lib, 'rb') as f:
        tail = b''
        while True:
            block = f.read(chunk)
            if not block:
                return False
            if _MARKER in tail + block:
                return True
            tail = block[-len(_MARKER):]


def _search_dirs(environ: Mapping[str, str]) -> List[str]:
    dirs = [d for d in environ.get('LD_LIBRARY_PATH', '').split(os.pathsep) if d]
    dirs += [os.path.join(p, 'lib') for p in environ.get('AMENT_PREFIX_PATH', '').split(
        os.pathsep) if p]
    dirs += [os.path.join(sys.prefix, 'lib'), '/opt/ros/jazzy/lib']
    return list(dict.fromkeys(dirs))


def security_problem(environ: Optional[Mapping[str, str]] = None) -> Optional[str]:
    """:return: why a run asked to be secured cannot be, or None (security not asked for, or
    the DDS in use can provide it)."""
    env = os.environ if environ is None else environ
    if env.get('ROS_SECURITY_ENABLE', '').strip().lower() != 'true':
        return None
    strategy = env.get('ROS_SECURITY_STRATEGY', '').strip() or 'Permissive'
    rmw = env.get('RMW_IMPLEMENTATION', '').strip()
    if rmw not in FASTDDS_RMWS:
        return None  # another middleware enforces (or refuses) security itself
    libs = fastdds_libraries(_search_dirs(env))
    if not libs:
        return None  # no Fast DDS found where we look: rmw decides
    if any(has_security_plugins(lib) for lib in libs):
        return None
    what = ('would fail inside the middleware' if strategy == 'Enforce' else
            'would silently run with no security at all')
    return (f'ROS_SECURITY_ENABLE=true (ROS_SECURITY_STRATEGY={strategy}) asks for DDS-Security, '
            f'but the Fast DDS in use ({libs[0]}) is built without it (the PyPI ROS wheels: '
            f'HAVE_SECURITY 0): {strategy} {what}. Refusing to start. Run secured graphs from '
            'the image built on a full ROS install (docker/Dockerfile.ros, README "Security"), '
            'or unset ROS_SECURITY_ENABLE to run unsecured knowingly.')
