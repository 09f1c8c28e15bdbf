"""Stand-ins for ``launch`` and ``launch_ros`` (not installable with the PyPI wheels; never
``pip install launch``, an unrelated program) that run a ``*.launch.py`` file and record what it
would start: every ``Node(...)`` with its name and its parameters evaluated as launch_ros does.

- launch arguments: the declared defaults, overridden by the given ``NAME=VALUE`` (an undeclared
  name or a missing required argument is an error, as with ``ros2 launch``);
- ``OpaqueFunction``: called with a context whose ``launch_configurations`` are those arguments;
- parameter values: a substitution (``LaunchConfiguration``) is performed and read as YAML (so
  ``"1"`` becomes an integer and ``""`` nothing, which launch_ros refuses), a
  ``ParameterValue(..., value_type=str)`` stays a string, a plain value keeps its type;
  ``SetParameter`` applies to every node after it.
"""

from contextlib import contextmanager
from dataclasses import dataclass, field
import importlib.util
from pathlib import Path
import sys
import types
from typing import Dict, List

import yaml


class LaunchError(Exception):
    """What ros2 launch would refuse."""


class Substitution:
    def perform(self, context) -> str:
        raise NotImplementedError


class LaunchConfiguration(Substitution):
    def __init__(self, name, default=None):
        self.name = name
        self.default = default

    def perform(self, context):
        if self.name in context.launch_configurations:
            return context.launch_configurations[self.name]
        if self.default is None:
            raise LaunchError(f'launch configuration {self.name!r} is not set')
        return perform(self.default, context)


class TextSubstitution(Substitution):
    def __init__(self, text=''):
        self.text = text

    def perform(self, context):
        return self.text


def perform(value, context) -> str:
    """Text of a substitution, a string or a list of both (launch's SomeSubstitutionsType)."""
    if isinstance(value, str):
        return value
    if isinstance(value, Substitution):
        return value.perform(context)
    if isinstance(value, (list, tuple)):
        return ''.join(perform(v, context) for v in value)
    raise LaunchError(f'not a substitution: {value!r}')


class Action:
    def __init__(self, *args, **kwargs):
        self.args = args
        self.kwargs = kwargs


class LaunchDescription:
    def __init__(self, entities=()):
        self.entities = list(entities)


class DeclareLaunchArgument(Action):
    def __init__(self, name, *, default_value=None, description='', **kwargs):
        super().__init__(name, **kwargs)
        self.name = name
        self.default_value = default_value
        self.description = description


class OpaqueFunction(Action):
    def __init__(self, *, function, args=None, kwargs=None):
        super().__init__()
        self.function = function
        self.fargs = list(args or [])
        self.fkwargs = dict(kwargs or {})


class Shutdown(Action):
    pass


class SetParameter(Action):
    def __init__(self, name, value):
        super().__init__(name, value)
        self.name = name
        self.value = value


class ParameterValue:
    def __init__(self, value, *, value_type=None):
        self.value = value
        self.value_type = value_type


class Node(Action):
    def __init__(self, *, package, executable, name=None, parameters=(), **kwargs):
        super().__init__(**kwargs)
        self.package = package
        self.executable = executable
        self.name = name
        self.parameters = list(parameters)


@dataclass
class Started:
    """A node the launch file starts, evaluated."""
    name: str
    package: str
    executable: str
    params_files: List[Path]
    parameters: Dict[str, object]
    required: bool = False
    respawn: bool = False
    arguments: List[str] = field(default_factory=list)
    nice: int = 0  # prefix='nice -n N'


def prefix_nice(prefix) -> int:
    """N of a Node's ``prefix='nice -n N'``; 0 without a prefix. Any other prefix is refused."""
    if prefix is None:
        return 0
    words = str(prefix).split()
    if len(words) != 3 or words[:2] != ['nice', '-n'] or not words[2].isdigit():
        raise LaunchError(f'unexpected prefix {prefix!r}')
    return int(words[2])


class Context:
    def __init__(self, configs):
        self.launch_configurations = dict(configs)


def evaluate_value(value, context, where):
    """A parameter value as launch_ros evaluates it."""
    if isinstance(value, ParameterValue):
        text = value.value if isinstance(value.value, str) else perform(value.value, context)
        if value.value_type is str:
            return text
        if value.value_type in (int, float):
            try:
                return value.value_type(yaml.safe_load(text))
            except (TypeError, ValueError):
                raise LaunchError(f'{where}: {text!r} is not a {value.value_type.__name__}')
        return evaluate_value(value.value, context, where)
    if isinstance(value, Substitution) or (isinstance(value, (list, tuple)) and value
                                           and any(isinstance(v, Substitution) for v in value)):
        text = perform(value, context)
        out = yaml.safe_load(text)
        if out is None:
            raise LaunchError(f'{where}: {text!r} evaluates to no value (launch_ros refuses it; '
                              'wrap it in ParameterValue(..., value_type=str))')
        return out
    if isinstance(value, str):
        return yaml.safe_load(yaml.dump(value))  # what launch_ros does to a plain string
    if isinstance(value, (bool, int, float)):
        return value
    if isinstance(value, (list, tuple)):
        return [evaluate_value(v, context, where) for v in value]
    raise LaunchError(f'{where}: unexpected parameter value {value!r}')


FAKES = {
    'launch': {'LaunchDescription': LaunchDescription},
    'launch.actions': {'DeclareLaunchArgument': DeclareLaunchArgument,
                       'OpaqueFunction': OpaqueFunction, 'Shutdown': Shutdown},
    'launch.substitutions': {'LaunchConfiguration': LaunchConfiguration,
                             'TextSubstitution': TextSubstitution},
    'launch_ros': {},
    'launch_ros.actions': {'Node': Node, 'SetParameter': SetParameter},
    'launch_ros.parameter_descriptions': {'ParameterValue': ParameterValue},
}


@contextmanager
def fake_modules():
    saved = {name: sys.modules.get(name) for name in FAKES}
    try:
        for name, attrs in FAKES.items():
            mod = types.ModuleType(name)
            mod.__dict__.update(attrs)
            sys.modules[name] = mod
        yield
    finally:
        for name, old in saved.items():
            if old is None:
                sys.modules.pop(name, None)
            else:
                sys.modules[name] = old


def load(path: Path):
    """The launch file's generate_launch_description() and its module, run on the fakes."""
    with fake_modules():
        spec = importlib.util.spec_from_file_location(f'launch_file_{path.stem}', path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.generate_launch_description(), module


def run(path: Path, **given) -> List[Started]:
    """The nodes ``ros2 launch <path> NAME:=VALUE ...`` would start, evaluated."""
    description, _ = load(path)
    declared = [e for e in description.entities if isinstance(e, DeclareLaunchArgument)]
    unknown = set(given) - {d.name for d in declared}
    if unknown:
        raise LaunchError(f'{path.name}: undeclared launch arguments {sorted(unknown)}')
    configs = {}
    for d in declared:
        if d.name in given:
            configs[d.name] = str(given[d.name])
        elif d.default_value is None:
            raise LaunchError(f'{path.name}: required launch argument {d.name!r} not given')
        else:
            configs[d.name] = perform(d.default_value, Context(configs))
    context = Context(configs)
    started, globals_ = [], {}

    def visit(entities):
        for e in entities:
            if isinstance(e, OpaqueFunction):
                visit(e.function(context, *e.fargs, **e.fkwargs) or [])
            elif isinstance(e, SetParameter):
                globals_[e.name] = evaluate_value(e.value, context, f'SetParameter {e.name}')
            elif isinstance(e, Node):
                name = perform(e.name, context)
                files, params = [], dict(globals_)
                for p in e.parameters:
                    if isinstance(p, dict):
                        params.update({k: evaluate_value(v, context, f'{name}.{k}')
                                       for k, v in p.items()})
                    else:
                        files.append(Path(perform(p, context)))
                started.append(Started(
                    name=name, package=e.package, executable=e.executable,
                    params_files=files, parameters=params,
                    required=isinstance(e.kwargs.get('on_exit'), Shutdown),
                    respawn=bool(e.kwargs.get('respawn', False)),
                    arguments=[perform(a, context) for a in e.kwargs.get('arguments', [])],
                    nice=prefix_nice(e.kwargs.get('prefix'))))
            elif not isinstance(e, (DeclareLaunchArgument, Action)):
                raise LaunchError(f'unexpected launch entity {e!r}')

    visit(description.entities)
    return started
