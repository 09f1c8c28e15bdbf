"""The public-dataset readers (time x sensors CSV + adjacency matrix/pairs, PEMS-style .npz, the
long table) feed the same training and evaluation, and refuse bad input naming row, cell or
file; evaluate takes the same data options as train."""

import json

import numpy as np
import pytest

from ttcx_predictor.data import load_generic, load_matrix_csv, load_npz, read_adjacency
from ttcx_predictor import evaluate, train

STEPS = 288  # one day of 5-minute steps


def day_values(days, n, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(days * STEPS)
    base = 60 + 10 * np.sin(2 * np.pi * t / STEPS)
    return base[:, None] * (1 + 0.1 * np.arange(n))[None] + rng.normal(0, 1, (len(t), n))


def write_matrix(path, values, ids, index=False):
    head = (['time'] if index else []) + ids
    rows = [','.join(head)] + [','.join(([str(i)] if index else []) + [f'{v:.3f}' for v in r])
                               for i, r in enumerate(values)]
    path.write_text('\n'.join(rows) + '\n')


def test_a_time_by_sensors_csv_with_an_adjacency_matrix(tmp_path):
    ids = ['773869', '767541', '767542']
    write_matrix(tmp_path / 'v.csv', day_values(2, 3), ids)
    (tmp_path / 'a.csv').write_text('1,0.5,0\n0,1,0.2\n0,0,1\n')
    s = load_matrix_csv(tmp_path / 'v.csv', tmp_path / 'a.csv')
    assert s.link_ids == ids and s.volumes.shape == (2, STEPS, 3) and s.step_min == 5.0
    assert s.adjacency == [[0, 1, 0], [0, 0, 1], [0, 0, 0]]  # diagonal dropped, weights > 0
    write_matrix(tmp_path / 'w.csv', day_values(1, 3), ids, index=True)
    assert load_matrix_csv(tmp_path / 'w.csv', tmp_path / 'a.csv').volumes.shape == (1, STEPS, 3)


@pytest.mark.parametrize('edit, match', [
    (lambda ln: ln[:3] + [ln[3].replace(',', ',,', 1)] + ln[4:], r'v\.csv: line 4: 4 cells'),
    (lambda ln: ln[:5] + [ln[5].rsplit(',', 1)[0] + ','] + ln[6:],
     r'line 6, column 3 \(link c\): missing'),
    (lambda ln: ln[:7] + [ln[7].replace(ln[7].split(',')[1], 'nan', 1)] + ln[8:],
     r'line 8, column 2 \(link b\): nan'),
    (lambda ln: ln[:9] + [ln[9].replace(ln[9].split(',')[0], 'x', 1)] + ln[10:],
     r"line 10, column 1 \(link a\): 'x' is not a number"),
    (lambda ln: ['a,b,a'] + ln[1:], r"header column 3: duplicate link id 'a'"),
])
def test_bad_matrix_csv_cells_are_named(tmp_path, edit, match):
    write_matrix(tmp_path / 'v.csv', day_values(1, 3), ['a', 'b', 'c'])
    lines = (tmp_path / 'v.csv').read_text().splitlines()
    (tmp_path / 'v.csv').write_text('\n'.join(edit(lines)) + '\n')
    (tmp_path / 'a.csv').write_text('a,b\nb,c\n')
    with pytest.raises(ValueError, match=match):
        load_matrix_csv(tmp_path / 'v.csv', tmp_path / 'a.csv')


@pytest.mark.parametrize('text, match', [
    ('1,0\n0,1\n', r'adj\.csv: adjacency matrix must be 3 x 3'),
    ('1,0,0,0\n0,1,0,0\n0,0,1,0\n0,0,0,1\n', 'must be 3 x 3'),
    ('1,0,0\n0,1,x\n0,0,1\n', r"adj\.csv:2: cell 3 'x' is not a number"),
    ('from,to\na,b\nb,zz\n', r"adj\.csv:3: unknown link 'zz'"),
    ('a;b\n', r'adj\.csv:1: expected "from_link,to_link\[,cost\]"'),
])
def test_bad_adjacency_is_refused_naming_the_line(tmp_path, text, match):
    (tmp_path / 'adj.csv').write_text(text)
    with pytest.raises(ValueError, match=match):
        read_adjacency(tmp_path / 'adj.csv', ['a', 'b', 'c'])


def test_a_pems_style_npz_with_a_distance_csv(tmp_path):
    data = np.stack([day_values(2, 4), day_values(2, 4, 1) / 100, day_values(2, 4, 2)], -1)
    np.savez(tmp_path / 'p.npz', data=data)
    (tmp_path / 'distance.csv').write_text('from,to,cost\n0,1,300.5\n1,2,200\n3,2,100\n')
    s = load_npz(tmp_path / 'p.npz', tmp_path / 'distance.csv', channel=1)
    assert s.link_ids == ['0', '1', '2', '3'] and s.volumes.shape == (2, STEPS, 4)
    assert np.allclose(s.volumes[1, 5], data[STEPS + 5, :, 1])
    assert s.adjacency[3][2] == 1 and s.adjacency[2][3] == 0
    data[100, 2, 1] = np.nan
    np.savez(tmp_path / 'bad.npz', data=data)
    with pytest.raises(ValueError, match=r'bad\.npz: data\[100, 2\] is not finite'):
        load_npz(tmp_path / 'bad.npz', tmp_path / 'distance.csv', channel=1)
    with pytest.raises(ValueError, match='channel 5 out of range'):
        load_npz(tmp_path / 'p.npz', tmp_path / 'distance.csv', channel=5)


@pytest.mark.parametrize('rows, match', [
    (['0,0,a,1', '0,0,a,2'], r'rows \[1, 2\]: duplicate \(day, step, link\) = \(0, 0, a\)'),
    (['0,0,a,1', '0,1,a,inf'], r'row 2: value inf is not a finite number'),
    (['0,0,a,1', '0,1,a,nan'], r"row 2: empty 'value' cell"),  # pyarrow reads NaN as null
    (['0,0,a,1', '0,1,a,'], r"row 2: empty 'value' cell"),
    (['0,0,a,1', '0,0,b,1', '0,1,a,2'], r'1 \(day, step, link\) cells are missing, the first '
                                        r'\(day 0, step 1, link b\)'),
])
def test_bad_long_tables_name_the_row(tmp_path, rows, match):
    (tmp_path / 't.csv').write_text('day,step,link,value\n' + '\n'.join(rows) + '\n')
    (tmp_path / 'adj.csv').write_text('a,b\n')
    with pytest.raises(ValueError, match=match):
        load_generic(tmp_path / 't.csv', tmp_path / 'adj.csv')


def test_train_and_evaluate_take_the_same_data_options(tmp_path, capsys):
    ids = ['s1', 's2', 's3', 's4']
    write_matrix(tmp_path / 'v.csv', day_values(5, 4), ids)
    (tmp_path / 'a.csv').write_text('s1,s2\ns2,s3\ns3,s4\n')
    data = ['--matrix', str(tmp_path / 'v.csv'), '--adjacency', str(tmp_path / 'a.csv')]
    assert train.main(data + ['--out', str(tmp_path / 'm.pt'), '--horizon', '3', '--d-model',
                              '8', '--heads', '2', '--layers', '1', '--epochs', '1',
                              '--max-windows', '64', '--split', '3,1,1',
                              '--no-progress']) == 0
    assert evaluate.main(data + ['--model', str(tmp_path / 'm.pt'), '--out',
                                 str(tmp_path / 'ev'), '--mape-min', '1',
                                 '--horizons', '5,15']) == 0
    res = (tmp_path / 'ev' / 'eval.md').read_text()
    assert '| stgp |' in res and '| historical average |' in res
    # the day split's validation day instead of its test day, when asked
    ck = train.read_checkpoint(tmp_path / 'm.pt')['trained']['days']
    assert evaluate.main(data + ['--model', str(tmp_path / 'm.pt'), '--out',
                                 str(tmp_path / 'va'), '--mape-min', '1', '--split',
                                 'validation']) == 0
    info = [json.loads((tmp_path / f / 'eval.json').read_text())['info'] for f in ('ev', 'va')]
    assert [i['test_days'] for i in info] == [ck['test'], ck['val']] and ck['test'] != ck['val']
    assert [i['split'] for i in info] == ['test', 'validation']
    # another network's data are refused with exit 2 and a message
    write_matrix(tmp_path / 'o.csv', day_values(5, 4), ['x1', 'x2', 'x3', 'x4'])
    (tmp_path / 'b.csv').write_text('x1,x2\n')
    assert evaluate.main(['--matrix', str(tmp_path / 'o.csv'), '--adjacency',
                          str(tmp_path / 'b.csv'), '--model', str(tmp_path / 'm.pt')]) == 2
    assert 'for another network' in capsys.readouterr().err
    assert train.main(['--hdf5', str(tmp_path / 'v.csv'), '--adjacency', str(tmp_path / 'a.csv'),
                       '--out', str(tmp_path / 'h.pt')]) == 2
    assert 'HDF5 input needs pandas' in capsys.readouterr().err
    assert train.main(['--npz', str(tmp_path / 'nope.npz'), '--adjacency',
                       str(tmp_path / 'a.csv'), '--out', str(tmp_path / 'h.pt')]) == 2
    assert 'nope.npz: no such file' in capsys.readouterr().err
