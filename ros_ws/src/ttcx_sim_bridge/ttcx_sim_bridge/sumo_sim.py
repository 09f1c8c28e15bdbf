"""The SUMO digital twin as a plain Python object (no rclpy): advance by control steps, measure
every link, close and reopen lanes.

The SUMO handle is injected (``libsumo`` by default; ``traci`` works the same), so tests and
in-process experiments run the exact code the bridge node runs.

Per control step and link the twin measures, over 1-s simulation steps:

- volume [veh/h]: vehicles that *entered* the link during the step, times 3600 / step;
- space-mean speed [m/s]: mean of the vehicles' speeds over the step, weighted by presence
  (NaN when no vehicle was on the link; 0 while every lane of the link is closed);
- travel time [s]: length / speed, free-flow time when the link was empty, +inf while every lane
  of the link is closed.

The per-second entry counts are kept for the step, so a simulated camera can count only the
seconds it was not slewing.

What is measured is what a traffic camera counts as traffic: in a user's scenario, vehicles of
the classes in :data:`NOT_COUNTED` (bicycles, e-scooters, trams and trains on a shared road
edge: the detector's classes are car, motorcycle, bus and truck) are left out of every volume
and speed. The twin's own demand is cars only.
"""

from dataclasses import dataclass, field
import math
from pathlib import Path
import tempfile
from typing import Dict, List, Optional, Sequence

import numpy as np
from ttcx_core.network import Network

from .demand import day_demand, DemandConfig, routes_xml
from .sumo_scenario import build_net, sumo_binary

# libsumo / traci constants (tc.LAST_STEP_VEHICLE_ID_LIST, tc.LAST_STEP_MEAN_SPEED)
_VAR_IDS = 0x12
_VAR_SPEED = 0x11

# SUMO vehicle classes a camera does not count as traffic volume
NOT_COUNTED = frozenset({'bicycle', 'scooter', 'pedestrian', 'wheelchair', 'tram', 'rail_urban',
                         'rail', 'rail_electric', 'rail_fast', 'subway', 'cable_car', 'ship',
                         'container', 'aircraft', 'drone'})


def net_edges(net_file: Path) -> set:
    """Ids of the normal (non-internal) edges of a SUMO .net.xml, read without starting SUMO."""
    import xml.etree.ElementTree as ET

    from .sumo_import import iter_xml
    try:
        return {e.get('id') for e in iter_xml(net_file)
                if e.tag == 'edge' and e.get('function') != 'internal'}
    except (OSError, EOFError, ET.ParseError) as err:
        raise SimError(f'cannot read SUMO network {net_file}: {err}') from err


_COUNTERS = ('total_teleports', 'total_arrived', 'diverted', 'stuck', 'total_loaded',
             'total_departed')


class SimError(RuntimeError):
    """SUMO failed or was given something it cannot do."""


@dataclass(frozen=True)
class SimConfig:
    seed: int = 0
    step_s: float = 60.0  # control step [s]
    sim_step_s: float = 1.0  # SUMO step length [s]
    begin_s: float = 0.0  # simulation start, seconds after midnight
    end_s: float = 86400.0
    meso: bool = False  # mesoscopic model (faster, coarser)
    time_to_teleport_s: float = 300.0  # SUMO's jam resolution; teleports are counted
    rerouting_period_s: float = 60.0  # rerouting device period
    demand: DemandConfig = field(default_factory=DemandConfig)
    sumocfg: str = ''  # a user's .sumocfg: its net and routes replace the generated demand
    output_dir: str = ''  # where the outputs a .sumocfg names go ('' = <work_dir>/sumo_output)

    def __post_init__(self):
        if self.step_s <= 0 or self.sim_step_s <= 0:
            raise ValueError('step_s and sim_step_s must be > 0')
        ratio = self.step_s / self.sim_step_s
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError('step_s must be a multiple of sim_step_s')
        if not 0 <= self.begin_s < self.end_s:
            raise ValueError('need 0 <= begin_s < end_s')


@dataclass
class StepMeasurement:
    """One control step of the twin. Arrays are over the network's links, in its order."""

    step: int
    time_s: float  # simulation time at the end of the step
    entered: np.ndarray  # [substeps, links] vehicles entering each link in each sim step
    volumes: np.ndarray  # [links] veh/h
    speeds: np.ndarray  # [links] m/s, NaN when empty
    travel_times: np.ndarray  # [links] s
    vehicles: int  # vehicles in the network at the end of the step
    teleports: int  # teleports that started during the step


class SumoSim:
    """A running twin of ``net``. ``advance()`` runs one control step."""

    def __init__(self, net: Network, config: SimConfig, net_file: Optional[Path] = None,
                 sumo=None, work_dir: Optional[Path] = None, routes_file: Optional[Path] = None):
        self.net = net
        if config.sumocfg:  # a user's scenario keeps its own SUMO step length
            from dataclasses import replace

            from ttcx_core.network import NetworkError

            from .sumo_import import scenario_step_length_s
            try:
                length = scenario_step_length_s(Path(config.sumocfg), config.step_s)
            except NetworkError as e:
                raise SimError(str(e)) from e
            if length is not None:
                config = replace(config, sim_step_s=length)
        self.config = config
        self.sumo = sumo
        self._tmp = None
        if work_dir is None:
            self._tmp = tempfile.TemporaryDirectory(prefix='ttcx-sumo-')
            work_dir = Path(self._tmp.name)
        self.work_dir = Path(work_dir)
        self.net_file = net_file
        self.routes_file = routes_file
        self.edges = [lk.sumo_edges[0] if lk.sumo_edges else lk.id for lk in net.links]
        self.lengths = np.array([lk.length_m for lk in net.links])
        self.free_tt = np.array([lk.length_m / lk.speed_limit for lk in net.links])
        self.lanes = [lk.lanes for lk in net.links]
        self.index = net.link_index()
        self.closed: Dict[str, set] = {}  # link id -> closed lane indices
        self.step = 0
        self.started = False
        self._prev_ids: List[frozenset] = [frozenset()] * len(self.edges)
        # the same as SUMO gave them (a tuple), None when unknown (after a snapshot)
        self._prev_seen: List[Optional[tuple]] = [()] * len(self.edges)
        self.total_teleports = 0
        self.total_arrived = 0
        self.diverted = 0  # vehicles sent to another exit by a closure
        self.stuck = 0  # could not be diverted: already committed to the link, or no exit left
        self.total_loaded = 0
        self._pending: Dict[str, List[int]] = {}  # full closures waiting for in-junction vehicles
        self.total_departed = 0
        self._kinds = {n.id: n.kind for n in net.nodes}
        # the edges into boundary nodes: where a vehicle cut off by a closure can leave the net
        self._exits = [lk.sumo_edges[0] if lk.sumo_edges else lk.id for lk in net.links
                       if self._is_boundary(lk.to_node)]
        # vehicles of NOT_COUNTED classes now in the simulation (a user's scenario only: the
        # twin's demand is cars, and this costs a call per second on the decision path)
        self.motor_only = bool(config.sumocfg)
        self.uncounted: set = set()
        self.redirected: Dict[str, str] = {}  # a .sumocfg's outputs: original -> run folder

    # -- life cycle ---------------------------------------------------------------------------
    def command(self) -> List[str]:
        c = self.config
        # the twin's traffic model; a user's .sumocfg keeps its own (below)
        model = {'time-to-teleport': f'{c.time_to_teleport_s:.0f}', 'collision.action': 'warn',
                 'device.rerouting.probability': '1',
                 'device.rerouting.period': f'{c.rerouting_period_s:.0f}',
                 'device.rerouting.pre-period': '0'}
        if c.sumocfg:
            from .sumo_import import redirect_outputs, sumocfg_files, sumocfg_options
            self.net_file = sumocfg_files(Path(c.sumocfg))[0]
            cmd = [sumo_binary('sumo'), '-c', str(c.sumocfg)]
            # a user's scenario routes its vehicles as it says (routes from duarouter or a
            # calibration stay theirs): no rerouting device (periodic rerouting of every vehicle
            # also crashed SUMO 1.28 on a public scenario's buses with stops: std::bad_alloc);
            # closures reroute the vehicles concerned (_reroute_around, _route_departures);
            # its own teleport and collision settings win over the twin's
            mine = sumocfg_options(Path(c.sumocfg))
            model = {k: v for k, v in model.items()
                     if not k.startswith('device.rerouting') and k not in mine}
            # the outputs the user's configuration names go to the run folder, never theirs
            out = Path(c.output_dir) if c.output_dir else self.work_dir / 'sumo_output'
            extra, self.redirected = redirect_outputs(Path(c.sumocfg), out)
            cmd += extra
            if self.routes_file is not None:  # a day made of its demand (scenario_days)
                cmd += ['--route-files', str(self.routes_file)]
        else:
            if self.net_file is None:
                self.net_file = build_net(self.net, self.work_dir)
            if self.routes_file is None:
                demand = day_demand(self.net, c.seed, c.demand)
                self.routes_file = self.work_dir / f'routes_seed{c.seed}.rou.xml'
                self.routes_file.write_text(routes_xml(demand, c.begin_s, c.end_s))
            cmd = [sumo_binary('sumo'), '-n', str(self.net_file), '-r', str(self.routes_file)]
        for name, value in model.items():
            cmd += [f'--{name}', value]
        cmd += ['--begin', f'{c.begin_s:.0f}', '--end', f'{c.end_s:.0f}',
                '--step-length', f'{c.sim_step_s}', '--seed', str(c.seed),
                '--no-step-log', 'true', '--no-warnings', 'true',
                '--duration-log.disable', 'true',
                # a closure can cut an OD pair completely (closing 1-2 leaves 71 no way to 12):
                # such a vehicle cannot be routed when it departs; SUMO drops it instead of
                # aborting, and the twin counts it (unroutable)
                '--ignore-route-errors', 'true',
                # snapshots (save_state) keep SUMO's random streams: a resumed run re-simulates
                # the steps after its snapshot exactly as the first time
                '--save-state.rng', 'true', '--save-state.precision', '17']
        if c.meso:
            cmd += ['--mesosim', 'true']
        return cmd

    def start(self, state_file: Optional[Path] = None, state: Optional[Dict] = None):
        """Start SUMO; with ``state_file`` (written by :meth:`save_state`) and ``state`` (its
        :meth:`state_dict`) it starts at the snapshot's time with its vehicles, flows and random
        streams (SUMO's ``--load-state``) and the twin's own counters and closures."""
        if self.sumo is None:
            import libsumo
            self.sumo = libsumo
        cmd = self.command()
        if state_file is not None:
            begin = cmd.index('--begin')
            cmd[begin + 1] = f'{float(state["time_s"]):.0f}'
            cmd += ['--load-state', str(state_file)]
        known = net_edges(self.net_file)
        missing = [e for e in self.edges if e not in known]
        if missing:
            raise SimError(f'the SUMO network {self.net_file} has no edge for links {missing}')
        try:
            self.sumo.start(cmd)
        except Exception as e:  # noqa: BLE001 - libsumo raises its own exception types
            raise SimError(f'SUMO did not start: {e}\ncommand: {" ".join(cmd)}') from e
        for e in self.edges:
            self.sumo.edge.subscribe(e, [_VAR_IDS, _VAR_SPEED])
        self.started = True
        if state is not None:
            self._restore(state)
        if self.motor_only:  # a resumed run: the vehicles its snapshot brought back
            self._note_uncounted(self.sumo.vehicle.getIDList())

    # -- snapshots ------------------------------------------------------------------------------
    def save_state(self, path: Path):
        """SUMO's state (vehicles and their routes and devices, flows' progress, traffic lights,
        random streams) into ``path``; the twin's own part is :meth:`state_dict`."""
        self.sumo.simulation.saveState(str(path))

    def state_dict(self) -> Dict:
        """What lives outside SUMO: the step, counters, the vehicles on each link at the last
        second (entry counting), closed lanes (SUMO's state does not keep lane permissions set
        through TraCI) and closures waiting for their link to empty."""
        return {'time_s': self.time_s, 'step': self.step,
                'prev_ids': [sorted(ids) for ids in self._prev_ids],
                'closed': {k: sorted(v) for k, v in self.closed.items()},
                'pending': {k: list(v) for k, v in self._pending.items()},
                **{k: getattr(self, k) for k in _COUNTERS}}

    def _restore(self, state: Dict):
        self.step = int(state['step'])
        self._prev_ids = [frozenset(ids) for ids in state['prev_ids']]
        self._prev_seen = [None] * len(self.edges)  # unknown order: compare as sets first
        for k in _COUNTERS:
            setattr(self, k, int(state[k]))
        self.closed = {k: set(v) for k, v in state['closed'].items()}
        self._pending = {k: list(v) for k, v in state['pending'].items()}
        for lid, lanes in self.closed.items():
            edge = self.edges[self._link(lid)]
            # a full closure still waiting for its link to empty keeps its lanes open
            self._disallow(edge, sorted(set(lanes) - set(self._pending.get(edge, ()))))

    def _note_uncounted(self, vehicles):
        cls = self.sumo.vehicle.getVehicleClass
        self.uncounted.update(v for v in vehicles if cls(v) in NOT_COUNTED)

    def close(self):
        if self.sumo is not None:
            try:
                self.sumo.close()
            except Exception:  # noqa: BLE001 - already closed or never started
                pass
        self.started = False
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    @property
    def time_s(self) -> float:
        return float(self.sumo.simulation.getTime())

    @property
    def unroutable(self) -> int:
        """Vehicles SUMO dropped at departure because no route existed (closures)."""
        pending = len(self.sumo.simulation.getPendingVehicles()) if self.started else 0
        return max(0, self.total_loaded - self.total_departed - pending)

    @property
    def finished(self) -> bool:
        return self.time_s >= self.config.end_s - 1e-9

    # -- one control step ---------------------------------------------------------------------
    def advance(self, on_substep=None) -> StepMeasurement:
        """One control step; ``on_substep(sim_time_s)`` is called after every SUMO step (the
        rendered cameras sample vehicle positions there)."""
        if not self.started:
            raise SimError('advance() before start()')
        c = self.config
        n_sub = int(round(c.step_s / c.sim_step_s))
        n = len(self.edges)
        # plain Python lists in the 1-s loop: it runs 60 times a step on the decision path of a
        # lockstep graph, and numpy's per-element indexing cost more than the arithmetic
        rows = []
        speed_sum = [0.0] * n
        presence = [0] * n
        prev, seen = self._prev_ids, self._prev_seen
        edges = list(enumerate(self.edges))
        teleports = 0
        sim = self.sumo.simulation
        get_results = self.sumo.edge.getAllSubscriptionResults
        unc = self.uncounted
        speed_of = self.sumo.vehicle.getSpeed if self.motor_only else None
        for k in range(n_sub):
            try:
                self.sumo.simulationStep()
            except Exception as e:  # noqa: BLE001
                raise SimError(f'SUMO failed at t={self.time_s:.0f} s: {e}') from e
            if self._pending:
                self._apply_pending()
            if self.closed and c.sumocfg:  # no rerouting device: departures avoid closures
                self._route_departures()
            if on_substep is not None:
                on_substep(self.time_s)
            teleports += sim.getStartingTeleportNumber()
            self.total_arrived += sim.getArrivedNumber()
            self.total_loaded += sim.getLoadedNumber()
            self.total_departed += sim.getDepartedNumber()
            if self.motor_only:
                self._note_uncounted(sim.getDepartedIDList())
                if unc:
                    unc.difference_update(sim.getArrivedIDList())
            res = get_results()
            row = [0] * n
            for i, e in edges:
                r = res.get(e)
                if not r:
                    continue
                ids = r[_VAR_IDS]
                mean_speed = None
                if unc and not unc.isdisjoint(ids):  # a bicycle on the link: motor vehicles only
                    ids = tuple(v for v in ids if v not in unc)
                    mean_speed = sum(speed_of(v) for v in ids) / len(ids) if ids else 0.0
                if ids != seen[i]:  # the same vehicles in the same order: nobody entered
                    now = frozenset(ids)
                    row[i] = len(now - prev[i])
                    prev[i], seen[i] = now, ids
                if ids:
                    speed_sum[i] += (r[_VAR_SPEED] if mean_speed is None else mean_speed) * \
                        len(ids)
                    presence[i] += len(ids)
            rows.append(row)
        entered = np.array(rows, dtype=float).reshape(n_sub, n)
        speed_sum, presence = np.array(speed_sum), np.array(presence, dtype=float)
        self.total_teleports += teleports
        volumes = entered.sum(axis=0) * 3600.0 / c.step_s
        with np.errstate(invalid='ignore', divide='ignore'):
            speeds = np.where(presence > 0, speed_sum / np.maximum(presence, 1), np.nan)
            tt = np.where(presence > 0, self.lengths / np.maximum(speeds, 0.1), self.free_tt)
        for lid, lanes in self.closed.items():
            if len(lanes) >= self.lanes[self.index[lid]]:
                tt[self.index[lid]] = math.inf
                speeds[self.index[lid]] = 0.0  # a camera sees a closed road: nothing moves
        m = StepMeasurement(step=self.step, time_s=self.time_s, entered=entered, volumes=volumes,
                            speeds=speeds, travel_times=tt,
                            vehicles=int(sim.getMinExpectedNumber()), teleports=teleports)
        self.step += 1
        return m

    # -- incidents ----------------------------------------------------------------------------
    def close_lanes(self, link_id: str, lanes: Sequence[int] = ()) -> List[int]:
        """Close lanes of a link (all when ``lanes`` is empty) and reroute every vehicle whose
        remaining route uses a link that became impassable. :return: the closed lane indices."""
        i = self._link(link_id)
        total = self.lanes[i]
        idx = sorted(set(lanes)) if lanes else list(range(total))
        bad = [x for x in idx if not 0 <= x < total]
        if bad:
            raise ValueError(f'link {link_id} has lanes 0..{total - 1}; got {bad}')
        edge = self.edges[i]
        self._disallow(edge, idx)
        self.closed.setdefault(link_id, set()).update(idx)
        if len(self.closed[link_id]) >= total:
            self._reroute_around(edge)  # routes are computed now, with the link closed
            if self._occupied(edge):
                # vehicles on the link, or inside the junction on their way into it, cannot turn
                # back: let them drive out, and shut the lanes as soon as the link is empty
                self._allow(edge, idx)
                self._pending[edge] = idx
        return idx

    def _disallow(self, edge: str, lanes):
        for x in lanes:
            self.sumo.lane.setDisallowed(f'{edge}_{x}', ['all'])

    def _allow(self, edge: str, lanes):
        for x in lanes:
            self.sumo.lane.setDisallowed(f'{edge}_{x}', [])

    def _committed(self, edge: str) -> List[str]:
        """Vehicles on a junction's internal lane whose next edge is ``edge``."""
        v = self.sumo.vehicle
        out = []
        for vid in v.getIDList():
            if v.getRoadID(vid).startswith(':'):
                route, at = v.getRoute(vid), v.getRouteIndex(vid)
                if at + 1 < len(route) and route[at + 1] == edge:
                    out.append(vid)
        return out

    def _occupied(self, edge: str) -> bool:
        return self.sumo.edge.getLastStepVehicleNumber(edge) > 0 or bool(self._committed(edge))

    def _apply_pending(self):
        for edge, lanes in list(self._pending.items()):
            if not self._occupied(edge):
                del self._pending[edge]
                self._disallow(edge, lanes)
                self._reroute_around(edge)  # anyone routed onto it in the meantime

    def reopen(self, link_id: str, lanes: Sequence[int] = ()):
        i = self._link(link_id)
        edge = self.edges[i]
        idx = sorted(set(lanes)) if lanes else sorted(self.closed.get(link_id, ()))
        self._pending.pop(edge, None)
        self._allow(edge, idx)
        left = self.closed.get(link_id, set()) - set(idx)
        if left:
            self.closed[link_id] = left
        else:
            self.closed.pop(link_id, None)

    def _route_departures(self):
        """A user's scenario (no rerouting device): the vehicles that departed in this SUMO step
        with a route through a fully closed link are rerouted around it."""
        departed = self.sumo.simulation.getDepartedIDList()
        if not departed:
            return
        driving = set(self.sumo.vehicle.getIDList())  # one may have arrived in the same second
        departed = [vid for vid in departed if vid in driving]
        for lid, lanes in list(self.closed.items()):
            i = self.index[lid]
            if len(lanes) >= self.lanes[i] and self.edges[i] not in self._pending:
                self._reroute_around(self.edges[i], departed)

    def _reroute_around(self, edge: str, vehicles: Optional[Sequence[str]] = None):
        """Reroute vehicles (``vehicles``, default: all in the net) whose remaining route uses
        the closed ``edge``. One that cannot reach its destination any more (e.g. already on the
        only approach) is sent to the nearest exit it can still reach, as a driver would turn
        off, instead of stalling at the junction."""
        v = self.sumo.vehicle
        exits = self._exits
        for vid in (v.getIDList() if vehicles is None else vehicles):
            route = v.getRoute(vid)
            at = v.getRouteIndex(vid)
            if edge not in route[at + 1:]:
                continue
            try:
                v.rerouteTraveltime(vid, False)
            except Exception:  # noqa: BLE001 - libsumo's TraCIException; keep the old route
                pass
            route = v.getRoute(vid)
            at = v.getRouteIndex(vid)
            if edge not in route[at + 1:]:
                continue
            options = []
            for ex in exits:
                r = self.sumo.simulation.findRoute(route[at], ex, vType=v.getTypeID(vid))
                if r.edges and edge not in r.edges:
                    options.append((r.travelTime, ex))
            for _, ex in sorted(options):
                try:
                    v.changeTarget(vid, ex)  # SUMO checks the vehicle can reach it from its lane
                    self.diverted += 1
                    break
                except Exception:  # noqa: BLE001 - libsumo's TraCIException: try the next exit
                    continue
            else:
                self.stuck += 1  # it waits at the closure (and may be teleported by SUMO)

    def _is_boundary(self, node_id: str) -> bool:
        return self._kinds.get(node_id) == 'boundary'

    def _link(self, link_id: str) -> int:
        if link_id not in self.index:
            raise ValueError(f'unknown link {link_id!r}')
        return self.index[link_id]
