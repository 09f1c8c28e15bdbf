"""One home per parameter default: what every node declares (read from its source with ``ast``,
no ROS started) equals its ``config/*.yaml``, name for name, type for type, value for value."""

from helpers.node_params import config, declared, declaring_modules, NODES, typed

# (node, parameter): why its config file leaves it out
NOT_IN_CONFIG = {
    ('controller', 'camera_id'): 'one per camera: the graph (or the launch file) sets it',
    ('detector', 'camera_id'): 'one per camera: the graph (or the launch file) sets it',
}


def test_every_node_that_declares_parameters_is_checked():
    checked = {info.source for info in NODES.values()}
    assert set(declaring_modules()) == checked


def test_every_declared_parameter_has_its_default_in_the_config_file_and_nothing_else_is_there():
    problems = []
    for node, info in NODES.items():
        code = declared(info.source)
        _, yaml_params = config(info)
        skip = {p for n, p in NOT_IN_CONFIG if n == node}
        for name in sorted(set(code) - set(yaml_params) - skip):
            problems.append(f'{info.config}: lacks {name} (declared {code[name]!r})')
        for name in sorted(set(yaml_params) - set(code)):
            problems.append(f'{info.config}: {name} is not a parameter of {node}')
        for name in sorted(set(code) & set(yaml_params)):
            if typed(code[name]) != typed(yaml_params[name]):
                problems.append(f'{info.config}: {name} is {yaml_params[name]!r}, '
                                f'{info.source.name} declares {code[name]!r}')
        for name in sorted(skip):
            if name not in code:
                problems.append(f'NOT_IN_CONFIG: {node} declares no {name}')
            elif name in yaml_params:
                problems.append(f'NOT_IN_CONFIG: {info.config} has {name} after all')
    assert not problems, '\n'.join(problems)


def test_each_config_file_is_keyed_by_its_node_name():
    for node, info in NODES.items():
        key, _ = config(info)
        # per-camera nodes are named <node>_<camera>: their file holds for every name
        assert key == (node if node not in ('controller', 'detector') else '/**'), info.config
