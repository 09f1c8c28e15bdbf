"""The experiments' command line: ``python -m ttcx_controller.experiments EXPERIMENT ...``."""

import argparse
from pathlib import Path
import sys

from ttcx_core.network import load_network, NetworkError

from . import __doc__ as DOC
from ..episode import EpisodeSpec, incidents_arg
from .report import report_link, report_network, report_route
from .run import graph_comparisons, grid_variants, parse_grid, run_all, VARIANTS


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='python -m ttcx_controller.experiments',
                                 description=DOC.split('\n\n')[0])
    ap.add_argument('experiment', choices=sorted(VARIANTS))
    ap.add_argument('--seeds', type=int, default=20, help='seeds 0..N-1 (paper: 20)')
    ap.add_argument('--first-seed', type=int, default=0)
    ap.add_argument('--out', type=Path, default=None, help='results folder')
    ap.add_argument('--graph', action='store_true',
                    help='run each variant through the node graph in lockstep (DDS)')
    ap.add_argument('--workers', type=int, default=1, help='in-process: seeds in parallel')
    ap.add_argument('--reuse', action='store_true',
                    help='keep the traces already in --out/runs (resume an interrupted run, or '
                         're-report); only missing runs are executed')
    ap.add_argument('--variants', default='', help='comma-separated subset of the variants')
    ap.add_argument('--grid', default='',
                    help='also run --grid-policy at every point of a parameter grid, e.g. '
                         '"gamma=5,20 forget=0.01,0.05 bonus=0,0.5" (keys: gamma, epsilon, '
                         'forget, bonus); with --variants, name the named ones to keep')
    ap.add_argument('--grid-policy', dest='grid_policy', default='lookahead',
                    choices=('picol', 'lookahead'))
    ap.add_argument('--begin-min', dest='begin_min', type=float, default=None)
    ap.add_argument('--end-min', dest='end_min', type=float, default=None)
    ap.add_argument('--warmup-steps', dest='warmup_steps', type=int, default=60)
    ap.add_argument('--scenario', default='flatbush',
                    help='the twin: a shipped scenario (flatbush; flatbush_paper_route: the '
                         "paper's route case, 12 -> 8 through 3-1) or a network YAML path")
    ap.add_argument('--model', default='flatbush_stgp',
                    help='predictor model ("" = persistence)')
    ap.add_argument('--forecast-every', dest='forecast_every', type=int, default=5)
    ap.add_argument('--closure', action='append', default=None,
                    help='LINK@START_MIN+DURATION_MIN (route default 3-1@300+120, link '
                         'default 2-1@300+120); "none" for no closure')
    ap.add_argument('--origin', default='12')
    ap.add_argument('--destination', default='8')
    ap.add_argument('--trip-start', type=float, default=290.0)
    ap.add_argument('--trips', type=int, default=30, help='route: trips, one per minute')
    return ap.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    exp = a.experiment
    closure = a.closure if a.closure is not None else \
        {'network': [], 'route': ['3-1@300+120'], 'link': ['2-1@300+120']}[exp]
    closure = [c for c in closure if c != 'none']
    try:
        incidents = incidents_arg(closure)
    except ValueError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    begin = a.begin_min if a.begin_min is not None else 0.0
    end = a.end_min if a.end_min is not None else \
        (a.trip_start + a.trips + 20.0 if exp == 'route' else 1440.0)
    base = EpisodeSpec(scenario=a.scenario, begin_min=begin, end_min=end, model=a.model,
                       forecast_every=a.forecast_every, warmup_steps=a.warmup_steps,
                       incidents=incidents, origin=a.origin if exp == 'route' else '',
                       destination=a.destination if exp == 'route' else '')
    try:
        grid = (a.grid_policy, parse_grid(a.grid)) if a.grid else None
    except ValueError as e:
        print(f'error: --grid: {e}', file=sys.stderr)
        return 2
    named = list(VARIANTS[exp](base))
    names = named
    if a.variants:
        names = [n for n in a.variants.split(',') if n]
        unknown = [n for n in names if n not in named]
        if unknown:
            print(f'error: unknown variants {unknown}; known: {named}', file=sys.stderr)
            return 2
    if grid:
        names = (names if a.variants else []) + list(grid_variants(exp, base, *grid))
    if exp == 'route' and not {'picol', 'predictor_only'} <= set(names):  # (no grid for route)
        print('error: route needs the variants picol and predictor_only', file=sys.stderr)
        return 2
    try:
        net = load_network(base.scenario)
    except NetworkError as e:
        print(f'error: --scenario: {e}', file=sys.stderr)
        return 2
    out = (a.out or Path('runs') / f'exp-{exp}').resolve()
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(a.first_seed, a.first_seed + a.seeds))
    results = run_all(exp, base, seeds, names, out, a.graph, a.workers, a.reuse, grid)
    if exp == 'network':
        text = report_network(net, results, out, base)
    elif exp == 'link':
        text = report_link(net, results, out, base)
    else:
        departures = [a.trip_start + i for i in range(a.trips)]
        text = report_route(net, results, out, base, departures)
    how = 'through the node graph (lockstep, DDS)' if a.graph else 'in-process'
    if a.graph:
        text += ('\n\n## The graph runs against the in-process runs of the same seeds\n\n'
                 + '\n'.join(graph_comparisons(out, seeds, names)))
    cmd = ' '.join(argv if argv is not None else sys.argv[1:])
    text += f'\n\nRun {how}: `python -m ttcx_controller.experiments {cmd}`\n'
    (out / 'results.md').write_text(text)
    print(text)
    print(f'wrote {out}/results.md, results.csv and figures')
    return 0
