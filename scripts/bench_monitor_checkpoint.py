"""What the monitor's checkpoints cost over a simulated day: its journal
(``RunSummary.save_state``: each save appends what came since the last one) against rewriting
the whole record at every save
(what ``monitor_state.pkl`` was before the twelfth session: one pickle of everything, renamed
over the old file). Fed as the graph feeds it: 1,440 steps of ``--links`` links, six cameras, a
forecast every five steps, a save every ``--every`` steps.

    ./ttcx run python scripts/bench_monitor_checkpoint.py [--links 19] [--every 20] [--rounds 3]

Prints one line per round and implementation, then the medians and their ratio.
"""

import argparse
import os
from pathlib import Path
import pickle
import statistics
import sys
import tempfile
import time

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / 'ros_ws/src/ttcx_sim_bridge'))
sys.path.insert(0, str(ROOT / 'ros_ws/src/ttcx_core'))

from ttcx_sim_bridge.monitor import RunSummary, STATE_FIELDS  # noqa: E402


def rewrite_everything(s: RunSummary, path: Path, run_id: str):
    """The baseline: the whole record pickled to a new file, renamed over the old one."""
    data = {'run_id': run_id, 'link_ids': list(s.link_ids), 'step_s': s.step_s,
            'start_s': s.start_s, **{k: getattr(s, k) for k in STATE_FIELDS}}
    tmp = path.with_name(path.name + '.tmp')
    with open(tmp, 'wb') as f:
        pickle.dump(data, f, protocol=pickle.HIGHEST_PROTOCOL)
    os.replace(tmp, path)


def day(save, links: int, every: int, folder: Path):
    s = RunSummary(link_ids=[str(i) for i in range(links)], step_s=60.0)
    rng = np.random.default_rng(0)
    spent, path = 0.0, folder / 'monitor_state.pkl'
    for t in range(1440):
        s.add_truth(t, rng.random(links) * 900, 60.0 * (t + 1), rng.random(links) * 60)
        s.add_fused(t, rng.random(links) * 900, rng.random(links) > 0.5, rng.random(links) * 60)
        for cam in range(6):
            s.add_orientation(str(cam + 1), t, t % 3)
        if t % 5 == 4:
            s.add_forecast(t, rng.random(links) * 900)
        if t % every == every - 1:
            t0 = time.perf_counter()
            save(s, path, 'bench')
            spent += time.perf_counter() - t0
    back = RunSummary(link_ids=list(s.link_ids), step_s=60.0)
    if save is RunSummary.save_state:  # the journal reads back whole
        assert back.load_state(path, 'bench') == '' and sorted(back.truth) == list(range(1440))
    return spent, path.stat().st_size


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--links', type=int, default=19, help='links of the network (Flatbush: 19)')
    ap.add_argument('--every', type=int, default=20, help="steps between saves (the monitor's "
                    'checkpoint_every)')
    ap.add_argument('--rounds', type=int, default=3)
    a = ap.parse_args(argv)
    if a.links < 1 or a.every < 1 or a.rounds < 1:
        ap.error('--links, --every and --rounds must be at least 1')
    spent = {'journal': [], 'rewrite everything': []}
    for r in range(a.rounds):
        for name, save in (('journal', RunSummary.save_state),
                           ('rewrite everything', rewrite_everything)):
            with tempfile.TemporaryDirectory() as d:
                s, size = day(save, a.links, a.every, Path(d))
            spent[name].append(s)
            print(f'round {r + 1}: {name}: {1000 * s:.0f} ms of saves in a day '
                  f'({1440 // a.every} saves), file {size / 1e3:.0f} KB', flush=True)
    med = {k: statistics.median(v) for k, v in spent.items()}
    print(f'median: journal {1000 * med["journal"]:.0f} ms, rewrite everything '
          f'{1000 * med["rewrite everything"]:.0f} ms a day: '
          f'{med["rewrite everything"] / med["journal"]:.1f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
