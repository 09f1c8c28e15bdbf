"""Running the experiments' variants: in-process (``episode.run_episode``) or through the node
graph in lockstep (the installed ``flatbush`` graph of ttcx_bringup, run by its launcher as a
process); either way every run leaves a ``trace.npz``."""

from dataclasses import replace
import itertools
import json
import multiprocessing
from pathlib import Path
import subprocess
import sys
from typing import Dict, List, Sequence

import numpy as np

from ttcx_core.metrics import trace_differences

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
        'picol': replace(base, policy='picol', task='route', epsilon=0.3),  # the paper's
        # beyond the paper (issue 16): no exploration, so the cameras settle on the route's
        # links and a closure on the route is seen in the step it starts (docs/results.md)
        'picol_0': replace(base, policy='picol', task='route', epsilon=0.0),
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


# the graph's wall-clock waits, long: a run is to reproduce the in-process run of its seed, and
# on a busy machine a default timeout (a peer taken at its last orientation, a step closed
# without a late decision) would change the run
PATIENCE = ['--set', 'sumo_bridge.lockstep_timeout_s=120.0',
            '--set', 'sumo_bridge.startup_timeout_s=300.0',
            '--set', 'controller_*.peer_timeout_s=120.0',
            '--set', 'predictor.step_timeout_s=120.0']


def run_in_graph(spec: EpisodeSpec, folder: Path, timeout_s: float = 3600.0) -> Dict:
    """Launch the lockstep graph for ``spec`` (with :data:`PATIENCE`); :return: the monitor's
    trace."""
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
           *graph_args(spec, inc), *PATIENCE, '--log-dir', str(folder)]
    with open(folder / 'launch.log', 'w') as log:
        rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT,
                            timeout=timeout_s).returncode
    if rc != 0 or not (folder / 'trace.npz').is_file():
        raise RuntimeError(f'graph run failed (exit {rc}); see {folder / "launch.log"}')
    return dict(np.load(folder / 'trace.npz'))


def compare_traces(in_process: Dict, graph: Dict) -> Dict:
    """The graph run's trace against the in-process run's of the same spec:
    ``{'equal', 'steps', 'differs' (keys), 'first_step', 'first_array'}``, the first step being
    the earliest row (step index) where a per-step array differs (None where only a whole-run
    array or a shape differs, or nothing)."""
    differs = trace_differences(in_process, graph)
    steps = len(np.asarray(graph.get('steps', in_process.get('steps', []))))
    first_step, first_array = None, (differs[0].split(' ')[0] if differs else None)
    for key in differs:
        if key not in in_process or key not in graph:
            continue
        x, y = np.asarray(in_process[key]), np.asarray(graph[key])
        if x.shape != y.shape or x.ndim == 0 or len(x) != steps:
            continue
        rows = x.reshape(len(x), -1)
        other = y.reshape(len(y), -1)
        if rows.dtype.kind == 'f':
            same = np.isclose(rows, other, rtol=1e-9, atol=1e-9, equal_nan=True).all(axis=1)
        else:
            same = (rows == other).all(axis=1)
        bad = np.nonzero(~same)[0]
        if len(bad) and (first_step is None or int(bad[0]) < first_step):
            first_step, first_array = int(bad[0]), key
    return {'equal': not differs, 'steps': steps, 'differs': differs,
            'first_step': first_step, 'first_array': first_array}


def comparison_text(c: Dict) -> str:
    """``trace equal: yes, 1440 steps`` or ``trace equal: no, 1440 steps, first differing
    step 17 (fused, ...)``."""
    if c['equal']:
        return f"trace equal: yes, {c['steps']} steps"
    where = f"step {c['first_step']}" if c['first_step'] is not None else 'the whole-run arrays'
    return (f"trace equal: no, {c['steps']} steps, first differing {where} "
            f"({c['first_array']}); arrays that differ: {', '.join(c['differs'])}")


def _run_seed(job) -> Dict[str, Dict]:
    """Every variant of one seed: :return: {variant: trace}. Through the graph, every variant
    (but the in-process-only oracle) also runs in-process and the two traces are compared
    (``compare.json`` beside the trace)."""
    experiment, base, names, out, graph, reuse, grid = job
    variants = {k: v for k, v in variants_for(experiment, base, grid).items() if k in names}
    day = None
    traces = {}
    for name, spec in variants.items():
        folder = out / 'runs' / f'seed{spec.seed:03d}' / name
        in_graph = graph and spec.policy != 'oracle'
        have = reuse and (folder / 'trace.npz').is_file()
        if have:
            traces[name] = dict(np.load(folder / 'trace.npz'))
        elif in_graph:
            traces[name] = run_in_graph(spec, folder)
        if have and (not in_graph or (folder / 'compare.json').is_file()):
            continue
        if day is None:
            day = record_day(spec)
        trace = run_episode(day, spec).trace()
        folder.mkdir(parents=True, exist_ok=True)
        if in_graph:
            np.savez_compressed(folder / 'trace_in_process.npz', **trace)
            c = compare_traces(trace, traces[name])
            (folder / 'compare.json').write_text(json.dumps(c, indent=1) + '\n')
            print(f'  seed {spec.seed} {name}: graph vs in-process: {comparison_text(c)}',
                  flush=True)
        else:
            np.savez_compressed(folder / 'trace.npz', **trace)
            traces[name] = trace
        print(f'  seed {spec.seed} {name}: done', flush=True)
    return traces


def graph_comparisons(out: Path, seeds: Sequence[int], names: Sequence[str]) -> List[str]:
    """Markdown lines: for every graph run under ``out/runs``, its trace against the
    in-process run's (from ``compare.json``)."""
    lines = []
    for s in seeds:
        for n in names:
            f = out / 'runs' / f'seed{s:03d}' / n / 'compare.json'
            if f.is_file():
                lines.append(f'- seed {s}, {n}: {comparison_text(json.loads(f.read_text()))}')
    return lines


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
