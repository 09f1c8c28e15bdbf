"""The SUMO twin's processes on mimalloc (``ttcx_sim_bridge.allocator``): the re-started process
has it mapped, ``TTCX_ALLOCATOR=glibc`` keeps glibc's, a bad value exits 2 naming the variable,
children started inside ``children_on_mimalloc`` get it and the environment is restored, and the
twin's traffic is the same vehicle for vehicle on both allocators."""

import os
import subprocess
import sys

from ttcx_sim_bridge.allocator import (children_on_mimalloc, ENV, mimalloc_library,
                                       running_on_mimalloc)

REEXEC = ('from ttcx_sim_bridge.allocator import reexec_on_mimalloc, running_on_mimalloc\n'
          'reexec_on_mimalloc()\n'
          'print("mapped" if running_on_mimalloc() else "not mapped")\n')


def _run(code: str, **env):
    full = {k: v for k, v in os.environ.items() if k not in (ENV, 'LD_PRELOAD')}
    full.update(env)
    return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          env=full, timeout=120)


def test_the_wheel_is_installed_and_found():
    lib = mimalloc_library()
    assert lib is not None and lib.endswith('libmimalloc.so.3') and os.path.isfile(lib)


def test_a_restarted_process_runs_on_mimalloc_and_glibc_is_kept_when_asked():
    on = _run(REEXEC)
    assert on.returncode == 0 and on.stdout.strip() == 'mapped', on.stderr
    off = _run(REEXEC, **{ENV: 'glibc'})
    assert off.returncode == 0 and off.stdout.strip() == 'not mapped', off.stderr


def test_a_bad_choice_exits_2_and_names_the_variable():
    bad = _run(REEXEC, **{ENV: 'tcmalloc'})
    assert bad.returncode == 2 and ENV in bad.stderr and 'tcmalloc' in bad.stderr
    assert bad.stdout == ''


def test_children_started_inside_the_block_preload_it_and_the_environment_is_restored(
        monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    monkeypatch.setenv('LD_PRELOAD', '')
    probe = 'from ttcx_sim_bridge.allocator import running_on_mimalloc as r; print(r())'
    with children_on_mimalloc() as lib:
        assert lib == mimalloc_library()
        inside = subprocess.run([sys.executable, '-c', probe], capture_output=True, text=True,
                                timeout=60)
    assert inside.stdout.split() == ['True'], inside.stderr
    assert os.environ['LD_PRELOAD'] == ''
    monkeypatch.setenv(ENV, 'glibc')
    with children_on_mimalloc() as lib:
        assert lib is None and os.environ['LD_PRELOAD'] == ''
    assert not running_on_mimalloc()  # the test process itself was never switched


TWIN = """
import hashlib, libsumo
from ttcx_sim_bridge.allocator import reexec_on_mimalloc, running_on_mimalloc
reexec_on_mimalloc()
from ttcx_core.network import load_network
from ttcx_sim_bridge.sumo_scenario import shipped_net_file
from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim
sim = SumoSim(load_network('flatbush'), SimConfig(seed=3, begin_s=8 * 3600, end_s=8 * 3600 + 900),
              net_file=shipped_net_file('flatbush'))
sim.start()
h = hashlib.sha256()
while not sim.finished:
    sim.advance()
    for v in sorted(libsumo.vehicle.getIDList()):
        h.update(f'{v}:{libsumo.vehicle.getPosition(v)}:{libsumo.vehicle.getSpeed(v)};'.encode())
print(running_on_mimalloc(), sim.total_arrived, h.hexdigest())
sim.close()
"""


def test_the_twin_is_the_same_vehicle_for_vehicle_on_both_allocators():
    """15 simulated minutes of the morning peak: every vehicle's position and speed after every
    step, hashed, on mimalloc and on glibc."""
    runs = {}
    for choice in ('mimalloc', 'glibc'):
        r = _run(TWIN, **{ENV: choice})
        assert r.returncode == 0, r.stderr[-2000:]
        runs[choice] = r.stdout.split()
    assert runs['mimalloc'][0] == 'True' and runs['glibc'][0] == 'False', runs
    assert int(runs['glibc'][1]) > 100, runs  # the peak: vehicles arrived
    assert runs['mimalloc'][1:] == runs['glibc'][1:], runs
