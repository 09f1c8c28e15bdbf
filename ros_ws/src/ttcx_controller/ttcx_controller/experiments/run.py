"""Running the experiments' variants: in-process (``episode.run_episode``) or through the node
graph in lockstep (the installed ``flatbush`` graph of ttcx_bringup, run by its launcher as a
process); either way every run leaves a ``trace.npz``."""

from dataclasses import replace
import itertools
import multiprocessing
from pathlib import Path
import subprocess
import sys
from typing import Dict, List, Sequence

import numpy as np

from ..episode import EpisodeSpec, record_day, run_episode


def installed_graph(name: str) -> Path:
    """``share/ttcx_bringup/graphs/<name>.yaml`` (found through the ament index)."""
    from ament_index_python.packages import get_package_share_directory, PackageNotFoundError
    try:
        path = Path(get_package_share_directory('ttcx_bringup')) / 'graphs' / f'{name}.yaml'
    except PackageNotFoundError:
        raise RuntimeError('--graph needs the ttcx_bringup package (the launcher and the '
                           'graphs) installed in the workspace') from None
    if not path.is_file():
        raise RuntimeError(f'no graph {path}')
    return path


# -- variants per experiment -------------------------------------------------------------------

def network_variants(base: EpisodeSpec) -> Dict[str, EpisodeSpec]:
    return {
        'picol': replace(base, policy='picol', task='network', epsilon=0.0),
        # beyond the paper: a learning rate sized to the loss differences (a few per cent of
        # the network volume per step) and light forgetting for changing traffic
        'picol_tuned': replace(base, policy='picol', task='network', epsilon=0.0, gamma=20.0,
                               forget=0.01),
        # beyond the paper (issue 16): PiCOL on the expected next-step state, tuned for capture,
        # and with the staleness bonus and more forgetting (capture traded for fusion); their
        # parameters were chosen on seed 100 (--grid; docs/results.md), not on reported seeds
        'lookahead': replace(base, policy='lookahead', task='network', epsilon=0.0, gamma=20.0,
                             forget=0.02),
        'lookahead_bonus': replace(base, policy='lookahead', task='network', epsilon=0.0,
                                   gamma=20.0, forget=0.1, bonus=0.5),
        'greedy': replace(base, policy='greedy', task='network'),
        'static': replace(base, policy='static'),
        'round_robin': replace(base, policy='round_robin'),
        'uniform': replace(base, policy='uniform'),
        'oracle': replace(base, policy='oracle', task='network'),
    }


def route_variants(base: EpisodeSpec) -> Dict[str, EpisodeSpec]:
    return {
        'picol': replace(base, policy='picol', task='route', epsilon=0.3),
        'predictor_only': replace(base, policy='round_robin', blind_after=base.warmup_steps),
    }


def link_variants(base: EpisodeSpec) -> Dict[str, EpisodeSpec]:
    return {
        'picol_0': replace(base, policy='picol', task='link', epsilon=0.0),
        'picol_3': replace(base, policy='picol', task='link', epsilon=0.3),
        'predictor_only': replace(base, policy='round_robin', blind_after=base.warmup_steps),
    }


VARIANTS = {'network': network_variants, 'route': route_variants, 'link': link_variants}
GRID_KEYS = ('gamma', 'epsilon', 'forget', 'bonus')  # what --grid may vary


def parse_grid(text: str) -> Dict[str, List[float]]:
    """``"gamma=5,20 bonus=0,0.5"`` -> {'gamma': [5.0, 20.0], 'bonus': [0.0, 0.5]}."""
    grid = {}
    for item in text.split():
        key, _, values = item.partition('=')
        if key not in GRID_KEYS:
            raise ValueError(f'grid key {key!r}: expected one of {", ".join(GRID_KEYS)}')
        try:
            grid[key] = [float(v) for v in values.split(',') if v]
        except ValueError:
            raise ValueError(f'grid {key}: {values!r} is not a list of numbers') from None
        if not grid[key]:
            raise ValueError(f'grid {key}: no value')
    return grid


def grid_variants(experiment: str, base: EpisodeSpec, policy: str,
                  grid: Dict[str, List[float]]) -> Dict[str, EpisodeSpec]:
    """One variant per point of ``grid`` for ``policy`` on the experiment's task, named like
    ``lookahead[bonus=0.5,gamma=20]``."""
    keys = sorted(grid)
    out = {}
    for values in itertools.product(*(grid[k] for k in keys)):
        over = dict(zip(keys, values))
        name = f'{policy}[' + ','.join(f'{k}={v:g}' for k, v in over.items()) + ']'
        out[name] = replace(base, policy=policy, task=experiment, **over)
    return out


def variants_for(experiment: str, base: EpisodeSpec, grid=None) -> Dict[str, EpisodeSpec]:
    """The experiment's named variants, plus a grid's (``(policy, grid)`` or None)."""
    out = dict(VARIANTS[experiment](base))
    if grid:
        out.update(grid_variants(experiment, base, *grid))
    return out


# -- running ---------------------------------------------------------------------------------

def graph_args(spec: EpisodeSpec, incidents_file: str) -> List[str]:
    """The launcher arguments that run ``spec`` through graphs/flatbush.yaml."""
    args = {'scenario': spec.scenario, 'seed': spec.seed, 'begin_min': float(spec.begin_min),
            'end_min': float(spec.end_min), 'model': spec.model,
            'forecast_every': spec.forecast_every, 'blind_after': spec.blind_after,
            'policy': spec.policy, 'task': spec.task, 'epsilon': float(spec.epsilon),
            'gamma': float(spec.gamma), 'forget': float(spec.forget), 'bonus': float(spec.bonus),
            'warmup_steps': spec.warmup_steps, 'origin': spec.origin,
            'destination': spec.destination, 'incidents_file': incidents_file}
    out = []
    for k, v in args.items():
        out += ['--arg', f'{k}={v}']  # the launcher keeps a string arg a string
    return out


def run_in_graph(spec: EpisodeSpec, folder: Path, timeout_s: float = 1800.0) -> Dict:
    """Launch the lockstep graph for ``spec``; :return: the monitor's trace."""
    if spec.meso or spec.peak_inflow != EpisodeSpec.peak_inflow:
        raise ValueError('--graph runs the bridge defaults: no --meso / --peak-inflow')
    folder.mkdir(parents=True, exist_ok=True)
    inc = ''
    if spec.incidents:
        f = folder / 'incidents.yaml'
        f.write_text('incidents:\n' + ''.join(
            f'  - {{link: "{c.link_id}", lanes: {list(c.lanes)}, start_min: {c.start_s / 60}, '
            f'duration_min: {c.duration_s / 60}}}\n' for c in spec.incidents))
        inc = str(f)
    cmd = [sys.executable, '-m', 'ttcx_bringup.launcher', str(installed_graph('flatbush')),
           *graph_args(spec, inc), '--log-dir', str(folder)]
    with open(folder / 'launch.log', 'w') as log:
        rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT,
                            timeout=timeout_s).returncode
    if rc != 0 or not (folder / 'trace.npz').is_file():
        raise RuntimeError(f'graph run failed (exit {rc}); see {folder / "launch.log"}')
    return dict(np.load(folder / 'trace.npz'))


def _run_seed(job) -> Dict[str, Dict]:
    """Every variant of one seed: :return: {variant: trace}."""
    experiment, base, names, out, graph, reuse, grid = job
    variants = {k: v for k, v in variants_for(experiment, base, grid).items() if k in names}
    day = None
    traces = {}
    for name, spec in variants.items():
        folder = out / 'runs' / f'seed{spec.seed:03d}' / name
        if reuse and (folder / 'trace.npz').is_file():
            traces[name] = dict(np.load(folder / 'trace.npz'))
            continue
        if graph and spec.policy != 'oracle':
            traces[name] = run_in_graph(spec, folder)
        else:
            if day is None:
                day = record_day(spec)
            summary = run_episode(day, spec)
            folder.mkdir(parents=True, exist_ok=True)
            trace = summary.trace()
            np.savez_compressed(folder / 'trace.npz', **trace)
            traces[name] = trace
        print(f'  seed {spec.seed} {name}: done', flush=True)
    return traces


def run_all(experiment: str, base: EpisodeSpec, seeds: Sequence[int], names: Sequence[str],
            out: Path, graph: bool = False, workers: int = 1,
            reuse: bool = False, grid=None) -> Dict[int, Dict[str, Dict]]:
    jobs = [(experiment, replace(base, seed=s), names, out, graph, reuse, grid)
            for s in seeds]
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover
        tqdm = None
    results = {}
    if workers > 1 and len(jobs) > 1 and not graph:
        # spawn: libsumo is one simulation per process, torch threads are set per process
        with multiprocessing.get_context('spawn').Pool(workers) as pool:
            it = pool.imap(_run_seed, jobs)
            for s, traces in zip(seeds, tqdm(it, total=len(jobs), desc=experiment,
                                             unit='seed') if tqdm else it):
                results[s] = traces
    else:
        for s, job in zip(seeds, tqdm(jobs, desc=experiment, unit='seed') if tqdm else jobs):
            results[s] = _run_seed(job)
    return results
