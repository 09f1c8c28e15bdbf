"""The day's demand: AM/PM peaks, OD flows between boundary nodes, seeded day-to-day variation."""

import numpy as np

from ttcx_sim_bridge.demand import (day_demand, DemandConfig, expected_vehicles, od_pairs,
                                    routes_xml)
from ttcx_core.network import load_network

NET = load_network('flatbush')


def test_od_pairs_connect_boundary_nodes_without_u_turns():
    pairs = od_pairs(NET)
    assert ('12-6', '1-8') in pairs and ('71-1', '1-70') not in pairs  # 71/70 is one road
    assert ('10-2', '2-10') not in pairs
    assert all(o.split('-')[0] in {'71', '9', '10', '11', '12'} for o, _ in pairs)
    assert all(d.split('-')[1] in {'70', '8', '10', '12'} for _, d in pairs)


def test_profile_has_am_and_pm_peaks_and_the_seed_decides_the_day():
    d = day_demand(NET, 1)
    hourly = d.total().reshape(24, -1).mean(axis=1)
    assert 6 <= int(np.argmax(hourly[:12])) <= 9  # AM peak
    assert 15 <= 12 + int(np.argmax(hourly[12:])) <= 19  # PM peak
    assert hourly[3] < 0.5 * hourly.max()  # night trough
    again = day_demand(NET, 1)
    other = day_demand(NET, 2)
    assert all(np.array_equal(d.flows[k], again.flows[k]) for k in d.flows)
    assert not all(np.allclose(d.flows[k], other.flows[k]) for k in d.flows)
    assert 0.7 < expected_vehicles(d) / expected_vehicles(other) < 1.4


def test_routes_file_is_sorted_by_departure_and_uses_edges():
    xml = routes_xml(day_demand(NET, 0, DemandConfig(slice_s=3600.0)), 3600.0, 7200.0)
    begins = [float(x.split('begin="')[1].split('"')[0]) for x in xml.splitlines()
              if '<flow' in x]
    assert begins == sorted(begins) and set(begins) == {3600.0}
    assert 'from="12-6"' in xml and 'period="exp(' in xml
