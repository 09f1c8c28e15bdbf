"""Bad input through the whole graph (the small version of scripts/fuzz_graph.py): a few hundred
Hypothesis-generated garbage messages and service requests interleaved with a short lockstep run
crash no node, leave the monitor's trace identical to a clean run of the same seed, and every
one is counted by each node that received it (rejected_total on /diagnostics)."""

import runpy

from conftest import ROOT


def test_garbage_changes_nothing_and_every_rejection_is_counted(tmp_path, capsys):
    fuzz_graph = runpy.run_path(str(ROOT / 'scripts/fuzz_graph.py'))
    rc = fuzz_graph['main'](['--messages', '300', '--steps', '16', '--garbage-share', '0.4',
                          '--out', str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert 'trace identical' in out and 'exits 0/0' in out, out
