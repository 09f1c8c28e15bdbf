"""The DDS-Security guard: a run asked to be secured never starts on a DDS without security."""

import os

from ttcx_core.security import has_security_plugins, security_problem


def test_nothing_is_refused_unless_security_is_asked_for():
    assert security_problem({}) is None
    assert security_problem({'ROS_SECURITY_ENABLE': 'false'}) is None


def test_enforce_and_permissive_are_refused_on_the_pypi_fast_dds():
    env = dict(os.environ, ROS_SECURITY_ENABLE='true', ROS_SECURITY_STRATEGY='Enforce')
    env.pop('RMW_IMPLEMENTATION', None)
    why = security_problem(env)
    assert why and 'built without it' in why and 'Enforce would fail' in why
    env['ROS_SECURITY_STRATEGY'] = ''  # ROS's default strategy is Permissive
    why = security_problem(env)
    assert why and 'Permissive would silently run with no security at all' in why


def test_another_rmw_or_a_fast_dds_with_the_plugins_is_not_refused(tmp_path):
    env = {'ROS_SECURITY_ENABLE': 'true', 'ROS_SECURITY_STRATEGY': 'Enforce'}
    assert security_problem(dict(env, RMW_IMPLEMENTATION='rmw_cyclonedds_cpp')) is None
    lib = tmp_path / 'libfastrtps.so.2.14.5'
    # the marker straddles a read-chunk boundary
    lib.write_bytes(b'\0' * 10 + b'DDS:Auth:PKI-DH:1.0' + b'\0' * 10)
    assert has_security_plugins(lib, chunk=16)
    env_secure = dict(env, LD_LIBRARY_PATH=str(tmp_path), AMENT_PREFIX_PATH='')
    # our own library dirs would be searched too: only the secured one may be found first
    assert has_security_plugins(lib) and security_problem(env_secure) is None
    lib.write_bytes(b'\0' * 64)
    assert not has_security_plugins(lib, chunk=16)
