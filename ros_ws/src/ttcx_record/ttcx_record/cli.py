"""Bags from the command line (in the TTC-X environment: ``./ttcx run python -m ttcx_record.cli``):

    record   -o BAG [--topics T ...] [--chunk-size B]    the recorder node until Ctrl-C
    play     BAG [--rate R] [--start-offset S] [--loop] [--topics T ...] [--exclude T ...]
    info     BAG                                         topics, types, counts, duration
    reindex  BAG                                         recover a bag whose recorder was killed
    evaluate BAG [--out DIR] [--warmup-steps N]          the experiment metrics of a recorded run

Exit status: 0 done, 2 bad input (not a bag, an unfinished bag, a missing topic) with one line
saying why.
"""

import argparse
import sys


def _ros_args(params):
    args = ['--ros-args']
    for k, v in params.items():
        if isinstance(v, list):
            v = '[' + ','.join(f"'{x}'" for x in v) + ']'
        elif isinstance(v, bool):
            v = 'true' if v else 'false'
        args += ['-p', f'{k}:={v}']
    return args


def parse_args(argv=None):
    ap = argparse.ArgumentParser(prog='python -m ttcx_record.cli', description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest='cmd', required=True)
    r = sub.add_parser('record', help='record topics into a new bag (Ctrl-C ends it)')
    r.add_argument('-o', '--output', default='', help='bag folder (default bags/ttcx-<time>)')
    r.add_argument('--topics', nargs='+', default=['*'], help='topics ("*": every TTC-X topic)')
    r.add_argument('--chunk-size', type=int, default=None, help='bytes per MCAP chunk')
    p = sub.add_parser('play', help='replay a bag with its timing and /clock')
    p.add_argument('bag')
    p.add_argument('--rate', type=float, default=1.0)
    p.add_argument('--start-offset', type=float, default=0.0, help='seconds into the bag')
    p.add_argument('--loop', action='store_true')
    p.add_argument('--topics', nargs='+', default=['*'])
    p.add_argument('--exclude', nargs='+', default=[''])
    p.add_argument('--clock', choices=['auto', 'bag_time', 'none'], default='auto')
    for name in ('info', 'reindex'):
        s = sub.add_parser(name)
        s.add_argument('bag')
    e = sub.add_parser('evaluate', help='experiment metrics of a recorded run')
    e.add_argument('bag')
    e.add_argument('--out', default='', help='output folder (default <bag>-eval)')
    e.add_argument('--warmup-steps', type=int, default=60)
    return ap.parse_args(argv)


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.cmd in ('record', 'play'):
        from ttcx_core.ros import ros_io
        if a.cmd == 'record':
            from .recorder_node import Recorder as Node
            params = {'output': a.output, 'topics': a.topics}
            if a.chunk_size is not None:
                params['chunk_size_bytes'] = a.chunk_size
        else:
            from .replayer_node import Replayer as Node
            params = {'bag': a.bag, 'rate': float(a.rate), 'start_offset_s': float(a.start_offset),
                      'loop': a.loop, 'topics': a.topics, 'exclude_topics': a.exclude,
                      'clock': a.clock}
        return ros_io.run(Node, ['ttcx_bag'] + _ros_args(params))
    from . import bag
    try:
        if a.cmd == 'info':
            with bag.BagReader(a.bag) as r:
                i = r.info
                print(f'bag {i.path}: storage {i.storage}, {i.message_count} messages, '
                      f'{i.duration_s:.3f} s')
                for t, (typ, n) in i.topics.items():
                    print(f'  {t:28s} {typ:36s} {n}')
        elif a.cmd == 'reindex':
            rep = bag.recover_bag(a.bag)
            if rep.action == 'intact':
                print(f'{rep.path}: complete bag, nothing to do')
            else:
                print(f'{rep.path}: recovered {sum(rep.messages.values())} messages in '
                      f'{rep.chunks} chunk(s) ({rep.dropped_bytes} B of torn tail dropped); '
                      f'the original file is in {rep.path}/unfinished/')
                for t, n in sorted(rep.messages.items()):
                    print(f'  {t:28s} {n}')
        else:
            from .evaluate import evaluate
            out = a.out or str(a.bag).rstrip('/') + '-eval'
            res, folder = evaluate(a.bag, out, a.warmup_steps)
            n = res['network']
            print(f'{res["steps"]} steps: captured {100 * (n["captured"] or 0):.1f} % of the '
                  f'network volume, FusionMAPE (5-min means) '
                  f'{100 * (n["fusion_mape_5min"] or 0):.1f} %; wrote {folder}/eval.md, '
                  'eval.json, trace.npz')
    except bag.BagError as e:
        print(f'error: {e}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
