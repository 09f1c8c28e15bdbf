"""The vision path on frames rendered from the SUMO twin, counted against the twin's truth."""

import pytest

from ttcx_detector.pipeline import CountingCore
from ttcx_sim_bridge.sumo_import import load_scenario
from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim
from ttcx_sim_bridge.twin_camera import TwinCameraView


def test_counts_from_rendered_twin_frames_match_the_twin(tmp_path):
    net, _, net_file = load_scenario('flatbush', 60.0)
    sim = SumoSim(net, SimConfig(seed=2, begin_s=8 * 3600.0, end_s=8 * 3600.0 + 180.0),
                  net_file=net_file, work_dir=tmp_path)
    sim.start()
    try:
        cam = TwinCameraView(sim, '1', 0)  # north to node 2: 1-2 outbound, 2-1 inbound
        core = CountingCore(cam.view, frame_rate=10.0)

        def on_substep(t):
            cam.sample(t)
            for k, frame in enumerate(cam.frames(10, 0.1)):
                core.process(frame, t + k * 0.1, 0.1)
        while not sim.finished:
            sim.advance(on_substep=on_substep)
    finally:
        sim.close()
    counted = {r.link_id: r for r in core.close_interval()}
    assert set(counted) == {'1-2', '2-1'} and sum(cam.crossed.values()) > 20
    for lid, truth in cam.crossed.items():
        assert abs(counted[lid].count - truth) <= max(2, 0.1 * truth), (counted, cam.crossed)
        assert counted[lid].speed == pytest.approx(10.0, abs=5.0)
