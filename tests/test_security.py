"""Asking for DDS-Security on the PyPI wheels (Fast DDS without security) stops the launcher
and any node before anything starts, with the reason; never a silent unsecured run."""

import os
import sys

from conftest import ROOT


def secure_env(ros_env, strategy):
    env = dict(ros_env, ROS_SECURITY_ENABLE='true', ROS_SECURITY_STRATEGY=strategy)
    env.pop('RMW_IMPLEMENTATION', None)
    return env


def test_the_launcher_refuses_enforce_without_dds_security(spawn, ros_env, tmp_path):
    proc, out = spawn([sys.executable, str(ROOT / 'scripts/ttcx_launch.py'),
                       str(ROOT / 'tests/graphs/two_nodes.yaml'), '--log-dir', str(tmp_path)],
                      secure_env(ros_env, 'Enforce'))
    assert proc.wait(timeout=30) == 2
    text = out.text()
    assert 'is built without it' in text and 'Refusing to start' in text
    assert 'started ' not in text  # nothing was started


def test_a_node_refuses_permissive_without_dds_security(spawn, ros_env):
    from ament_index_python.packages import get_package_prefix
    exe = os.path.join(get_package_prefix('ttcx_core'), 'lib/ttcx_core',
                       'network_node')
    proc, out = spawn([exe], secure_env(ros_env, 'Permissive'))
    assert proc.wait(timeout=30) == 2
    assert 'Permissive would silently run with no security at all' in out.text()
