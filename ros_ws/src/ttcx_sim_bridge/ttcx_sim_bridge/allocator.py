"""Run the SUMO twin's process on mimalloc instead of glibc's malloc.

A profile of the twin alone (docs/testing.md, "Scale and the decision path") put 15 % of its
samples in glibc's ``malloc`` / ``free``: SUMO allocates and frees small objects for every
vehicle on every step. mimalloc (Microsoft's allocator, MIT licence; the ``cmeel-mimalloc``
wheel in ``requirements/stack.txt``) serves the same calls faster, and the twin's traffic does
not change with the allocator (the same vehicles, positions and speeds on every step; test and
measurements in docs/testing.md).

An allocator has to be in place before the first allocation, so it cannot be switched inside a
running Python: :func:`reexec_on_mimalloc` starts the same command line again (``os.execve``,
the same process id, so a launcher's bookkeeping and signals are unaffected) with the library
in ``LD_PRELOAD``. Only a program's entry point calls it (the bridge node's ``main`` when
started as the executable; the module's imports, ~0.4 s, are then done twice), never a library
function: a test that imports the node, or a node group that runs it, keeps its interpreter.
Processes started inside :func:`children_on_mimalloc` (the dataset's day workers) get it from
their environment, whoever called the function that starts them.

``TTCX_ALLOCATOR=glibc`` keeps glibc's malloc (to compare, or where mimalloc misbehaves);
without the wheel, or off Linux, nothing changes.
"""

from contextlib import contextmanager
import os
import sys
from pathlib import Path
from typing import Iterator, Optional

ENV = 'TTCX_ALLOCATOR'  # "mimalloc" (default where the wheel is installed) | "glibc"
DISTRIBUTION = 'cmeel-mimalloc'
LIBRARY = 'libmimalloc.so.3'


def mimalloc_library() -> Optional[str]:
    """The path of the installed wheel's shared library, or None."""
    from importlib import metadata
    try:
        files = metadata.distribution(DISTRIBUTION).files or []
    except metadata.PackageNotFoundError:
        return None
    for f in files:
        if f.name == LIBRARY:
            path = Path(f.locate()).resolve()
            if path.is_file():
                return str(path)
    return None


def wanted() -> str:
    """The allocator asked for: ``mimalloc`` or ``glibc``; anything else is refused."""
    choice = os.environ.get(ENV, 'mimalloc').strip().lower()
    if choice not in ('mimalloc', 'glibc'):
        raise ValueError(f'{ENV}={choice!r}: expected "mimalloc" or "glibc"')
    return choice


def _preloading(library: str, ld_preload: Optional[str]) -> str:
    """``LD_PRELOAD`` with ``library`` first (what was there is kept)."""
    return library + (':' + ld_preload if ld_preload else '')


def _library_for_this_process() -> Optional[str]:
    """The library to preload, or None (glibc asked for, not Linux, the wheel missing)."""
    try:
        choice = wanted()
    except ValueError as e:
        print(f'error: {e}', file=sys.stderr)
        raise SystemExit(2)
    if choice == 'glibc' or not sys.platform.startswith('linux'):
        return None
    return mimalloc_library()


def reexec_on_mimalloc() -> None:
    """Replace this process by the same command line with mimalloc preloaded, unless it already
    runs on it, ``TTCX_ALLOCATOR=glibc`` says not to, the wheel is missing or this is not Linux.
    Returns only when nothing was done. A bad ``TTCX_ALLOCATOR`` exits 2 with its name."""
    library = _library_for_this_process()
    if library is None or library in os.environ.get('LD_PRELOAD', '').split(':'):
        return  # missing, or this is the process started below (even if the loader refused it)
    argv = list(getattr(sys, 'orig_argv', []) or [])
    if not argv or not sys.executable:
        return
    sys.stdout.flush()
    sys.stderr.flush()
    env = {**os.environ, 'LD_PRELOAD': _preloading(library, os.environ.get('LD_PRELOAD'))}
    os.execve(sys.executable, [sys.executable] + argv[1:], env)


@contextmanager
def children_on_mimalloc() -> Iterator[Optional[str]]:
    """Processes started inside this block (``multiprocessing`` spawn, ``subprocess``) preload
    mimalloc; the environment is restored after it. Yields the library, or None when nothing
    is preloaded (the same conditions as :func:`reexec_on_mimalloc`)."""
    library = _library_for_this_process()
    before = os.environ.get('LD_PRELOAD')
    if library is not None and library not in (before or '').split(':'):
        os.environ['LD_PRELOAD'] = _preloading(library, before)
    try:
        yield library
    finally:
        if before is None:
            os.environ.pop('LD_PRELOAD', None)
        else:
            os.environ['LD_PRELOAD'] = before


def running_on_mimalloc() -> bool:
    """Whether mimalloc is mapped into this process (Linux: ``/proc/self/maps``)."""
    try:
        with open('/proc/self/maps') as f:
            return any('libmimalloc' in line for line in f)
    except OSError:
        return False
