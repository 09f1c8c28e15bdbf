"""How much of a user's scenario's measured volume the non-counted classes would have been
(``sumo_sim.NOT_COUNTED``: bicycles, e-scooters, trams, trains): the twin run twice over its
first minutes, counting as a camera does and counting every SUMO vehicle.

    ./ttcx run python scripts/scenario_classes.py /path/city.sumocfg [--minutes 30]
"""

import argparse
from pathlib import Path


def network_volume(cfg: str, minutes: int, motor_only: bool) -> float:
    """Mean over the steps of the network volume (veh/h summed over links)."""
    from ttcx_sim_bridge.sumo_import import load_scenario, scenario_window_min
    from ttcx_sim_bridge.sumo_sim import SimConfig, SumoSim
    net, sumocfg, _ = load_scenario(cfg)
    begin_s = scenario_window_min(Path(cfg)).get('begin_min', 0.0) * 60.0
    sim = SumoSim(net, SimConfig(sumocfg=sumocfg, begin_s=begin_s,
                                 end_s=begin_s + 60.0 * minutes))
    sim.motor_only = motor_only  # False: every SUMO vehicle counted (before NOT_COUNTED)
    sim.start()
    try:
        return sum(sim.advance().volumes.sum() for _ in range(minutes)) / minutes
    finally:
        sim.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('sumocfg')
    ap.add_argument('--minutes', type=int, default=30)
    a = ap.parse_args(argv)
    counted = network_volume(a.sumocfg, a.minutes, True)
    every = network_volume(a.sumocfg, a.minutes, False)
    share = 100.0 * (1.0 - counted / every) if every else 0.0
    print(f'{a.sumocfg}, first {a.minutes} min: network volume {counted:,.0f} veh/h as a camera '
          f'counts, {every:,.0f} with every SUMO vehicle: {share:.1f} % not counted')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
