"""node_group: several nodes of the graph in one process with one executor (the ROS 2 component
container idea, for the PyPI wheels): ``ttcx launch GRAPH --group controller`` starts the
per-camera controllers this way instead of one process each.

    node_group MEMBERS.yaml        (written by the launcher into <run>/params/)

``MEMBERS.yaml``: ``members: [{name, package, executable, ros_args}]``, ``executor``. Each
member's class is found from its executable's entry point (``<module>:main``): the one
``rclpy`` Node subclass that module defines; it is made with its own command-line arguments
(``cli_args``: its name, its parameters files), so it has the name and parameters it would have
in a process of its own. The node class must take rclpy's node options (``def __init__(self,
**node_options)``). ``executor: events`` in the file (the default; the launcher's
``--group-executor``): the group spins on rclpy's experimental EventsExecutor when every
member's class allows it (``EVENTS_EXECUTOR = True``: the controllers, whose default trigger's
timers run on the wall clock; that executor's timers do not follow simulated time); otherwise,
and with ``executor: single``, on the single-threaded one.

Exit status: a member's own (the first ``SystemExit``, e.g. 2 for bad parameters); 2 when the
members file or a member's class is wrong (nothing was started).
"""

import importlib
from importlib import metadata
import inspect
from pathlib import Path
import sys
from typing import Callable, List

import yaml


class GroupError(Exception):
    """The members file or a member's node class is wrong."""


def node_class(package: str, executable: str):
    """The rclpy Node subclass behind ``package``'s console script ``executable``."""
    from rclpy.node import Node
    try:
        eps = metadata.distribution(package.replace('_', '-')).entry_points
    except metadata.PackageNotFoundError:
        raise GroupError(f'package {package!r} is not installed (is the workspace built?)') \
            from None
    ep = next((e for e in eps if e.group == 'console_scripts' and e.name == executable), None)
    if ep is None:
        raise GroupError(f'package {package!r} has no executable {executable!r}')
    module = importlib.import_module(ep.value.partition(':')[0])
    classes = [c for _, c in inspect.getmembers(module, inspect.isclass)
               if issubclass(c, Node) and c is not Node and c.__module__ == module.__name__]
    if len(classes) != 1:
        raise GroupError(f'{module.__name__} ({package}/{executable}) defines '
                         f'{len(classes)} node classes; a group member needs exactly one')
    params = inspect.signature(classes[0].__init__).parameters
    if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
        raise GroupError(f'{classes[0].__qualname__} ({package}/{executable}) takes no node '
                         'options (def __init__(self, **node_options)): it cannot share a '
                         'process')
    return classes[0]


def makers(members_file: Path) -> List[Callable]:
    try:
        data = yaml.safe_load(Path(members_file).read_text())
        members = data['members']
        if not isinstance(members, list) or not members:
            raise ValueError('members: a non-empty list')
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError) as e:
        raise GroupError(f'{members_file}: {e}') from None
    out = []
    for i, m in enumerate(members):
        try:
            cls = node_class(m['package'], m['executable'])
            ros_args = [str(a) for a in m.get('ros_args') or []]
        except (KeyError, TypeError) as e:
            raise GroupError(f'{members_file}: members[{i}]: {e}') from None

        def make(cls=cls, ros_args=ros_args):
            return cls(cli_args=['--ros-args'] + ros_args, use_global_arguments=False)
        make.__name__ = str(m.get('name', f'member {i}'))
        make.cls = cls
        out.append(make)
    return out


def executor_choice(members_file: Path) -> str:
    """The members file's ``executor``: events (default) or single."""
    choice = str((yaml.safe_load(Path(members_file).read_text()) or {}).get('executor',
                                                                           'events'))
    if choice not in ('single', 'events'):
        raise GroupError(f'{members_file}: executor: single or events, got {choice!r}')
    return choice


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ('-h', '--help'):
        print(__doc__)
        return 0 if argv else 2
    try:
        made = makers(Path(argv[0]))
        executor_choice(Path(argv[0]))
    except GroupError as e:
        print(f'[node_group] fatal: {e}', file=sys.stderr, flush=True)
        return 2
    from ttcx_core.ros import ros_io
    print(f'[node_group] {len(made)} nodes in one process: '
          f'{", ".join(m.__name__ for m in made)}', flush=True)
    # executor: events (the default): the EventsExecutor where every member allows it (the
    # controllers in their default trigger); the single-threaded executor rebuilds a wait set of
    # every entity of every member before each callback, most of a 100-camera group's time
    events = executor_choice(Path(argv[0])) == 'events' and \
        all(getattr(m.cls, 'EVENTS_EXECUTOR', False) for m in made)
    return ros_io.run_nodes(made, [sys.argv[0]] + argv[1:], events_executor=events)


if __name__ == '__main__':
    sys.exit(main())
