"""A TTC-X run in one process (no rclpy, no DDS): the SUMO twin, the simulated cameras, the
predictor and one controller per camera, stepped in the same order as the lockstep graph, so the
same seed gives the same run (and the same ``trace.npz``) both ways.

Per step t (as in the graph): the twin advances step t with the orientations commanded for t;
each camera observes; the predictor fuses and publishes s^f_t; every controller decides step
t + 1 from s^f_t and the other cameras' step-t actions, and commands its camera at the end of
step t.

The cameras never change the traffic, so one recorded day of the twin (``record_day``) serves
every policy of a seed; the graph runs the live twin and must agree.
"""

from dataclasses import dataclass, field, replace
from typing import List, Optional, Sequence, Tuple

import numpy as np
from ttcx_core.metrics import JointActions
from ttcx_core.network import coverage, orientation_masks
from ttcx_sim_bridge.cameras import Closure, ClosureSchedule, SimCameras
from ttcx_sim_bridge.demand import DemandConfig
from ttcx_sim_bridge.monitor import RunSummary
from ttcx_sim_bridge.sumo_import import load_scenario
from ttcx_sim_bridge.sumo_sim import SimConfig, StepMeasurement, SumoSim

from .baselines import camera_rng, make_policy, PolicyConfig
from .picol import Feedback, make_loss

@dataclass(frozen=True)
class EpisodeSpec:
    scenario: str = 'flatbush'
    seed: int = 0
    begin_min: float = 0.0
    end_min: float = 1440.0
    meso: bool = False
    peak_inflow: float = 2400.0
    incidents: Tuple[Closure, ...] = ()
    model: str = 'flatbush_stgp'  # predictor: shipped model / checkpoint; '' = persistence
    forecast_every: int = 5
    blind_after: int = -1  # predictor-only baseline from this step on
    policy: str = 'picol'
    task: str = 'network'
    origin: str = ''  # route task
    destination: str = ''
    gamma: float = 1.0
    epsilon: float = 0.0
    warmup_steps: int = 60
    forget: float = 0.0
    bonus: float = 0.0  # lookahead: staleness weight
    dwell_steps: int = 5
    static_orientation: int = 0

    def day_key(self) -> Tuple:
        """What the recorded twin depends on (not the cameras or the predictor)."""
        return (self.scenario, self.seed, self.begin_min, self.end_min, self.meso,
                self.peak_inflow, tuple((c.start_s, c.link_id, c.lanes, c.duration_s)
                                        for c in self.incidents))

    def policy_config(self, num_orientations: int) -> PolicyConfig:
        return PolicyConfig(num_orientations=num_orientations,
                            static_orientation=min(self.static_orientation,
                                                   num_orientations - 1),
                            dwell_steps=self.dwell_steps, gamma=self.gamma,
                            epsilon=self.epsilon, warmup_steps=self.warmup_steps,
                            forget=self.forget, bonus=self.bonus)


@dataclass
class Day:
    """A recorded run of the twin."""

    net: object
    step_s: float
    sim_step_s: float
    steps: List[StepMeasurement] = field(default_factory=list)
    closures: List[str] = field(default_factory=list)  # log lines


def load_net(spec: EpisodeSpec):
    net, sumocfg, net_file = load_scenario(spec.scenario, 60.0)
    return net, sumocfg, net_file


def record_day(spec: EpisodeSpec, progress=None) -> Day:
    """Run the twin once for the spec's seed, window and incidents (what the bridge does)."""
    net, sumocfg, net_file = load_net(spec)
    config = SimConfig(seed=spec.seed, step_s=net.step_s, begin_s=60.0 * spec.begin_min,
                       end_s=60.0 * spec.end_min, meso=spec.meso, sumocfg=sumocfg,
                       demand=DemandConfig(peak_inflow=spec.peak_inflow))
    schedule = ClosureSchedule(net)
    for c in spec.incidents:
        schedule.add(replace(c))
    sim = SumoSim(net, config, net_file=net_file)
    day = Day(net, sim.config.step_s, sim.config.sim_step_s)  # a .sumocfg's own step length
    sim.start()
    try:
        while not sim.finished:
            started, lifted = schedule.apply(sim)
            day.closures += [f'{c.link_id} closed at {sim.time_s:.0f} s' for c, _ in started]
            day.closures += [f'{c.link_id} reopened at {sim.time_s:.0f} s' for c in lifted]
            day.steps.append(sim.advance())
            if progress is not None:
                progress()
    finally:
        sim.close()
    return day


def task_weights(task: str, loss, volumes: np.ndarray, travel_times: np.ndarray,
                 step: int) -> np.ndarray:
    """The task's weight vector for a state (the oracle's and the regret's, on the truth)."""
    fb = Feedback(step, volumes, np.where(np.isfinite(travel_times), travel_times, 0.0),
                  np.zeros(len(volumes), dtype=bool))
    return loss.weights(fb)


def run_episode(day: Day, spec: EpisodeSpec, predictor_model=None) -> RunSummary:
    """Replay ``day`` with the spec's predictor and policy; :return: the run's RunSummary
    (what the monitor node records in the graph)."""
    from ttcx_predictor.core import make_forecaster, PredictorCore
    from ttcx_predictor.fusion import ObservationValidator
    net = day.net
    model = predictor_model if predictor_model is not None else \
        make_forecaster(net, spec.model)
    core = PredictorCore(net, model, forecast_every=spec.forecast_every,
                         blind_after=spec.blind_after)
    validator = ObservationValidator(net.link_ids)
    cameras = SimCameras(net, {c.camera_id: 0 for c in net.cameras})
    ids = [c.camera_id for c in net.cameras]
    oracle = spec.policy == 'oracle'
    policies = {}
    if oracle:
        joint = JointActions(net)
        truth_loss = make_loss(spec.task, net, spec.origin, spec.destination)
    else:
        for cam in net.cameras:
            policies[cam.camera_id] = make_policy(
                spec.policy, spec.policy_config(cam.num_orientations),
                camera_rng(spec.seed, cam.camera_id), orientation_masks(net, cam.camera_id),
                make_loss(spec.task, net, spec.origin, spec.destination))
    summary = RunSummary(link_ids=list(net.link_ids), step_s=day.step_s)
    actions = {cid: 0 for cid in ids}  # step 0: every camera at its initial orientation
    for i, m in enumerate(day.steps):
        t = m.step
        start = m.time_s - day.step_s
        heard = {}
        for cid in ids:
            o = cameras.observe(cid, start, day.sim_step_s, m.entered, m.speeds)
            summary.add_orientation(cid, t, o.orientation)
            obs, _ = validator.check(cid, t, o.slewing, o.link_ids, o.volumes, o.speeds,
                                     o.counts)
            heard[cid] = obs
        summary.add_truth(t, m.volumes, m.time_s, m.travel_times)
        out = core.step(t, heard, (m.time_s % 86400.0) / 60.0)
        summary.add_fused(t, out.volumes, out.observed, out.travel_times)
        if out.forecast is not None:
            summary.add_forecast(t, out.forecast[0])
        if i + 1 >= len(day.steps):
            break
        if oracle:
            nxt = day.steps[i + 1]
            decided = joint.best(task_weights(spec.task, truth_loss, nxt.volumes,
                                              nxt.travel_times, t + 1))
            probs = {}
        else:
            decided, probs = {}, {}
            for cid in ids:
                fb = Feedback(t, out.volumes, out.travel_times,
                              coverage(net, actions, exclude=cid), observed=out.observed)
                decided[cid], probs[cid] = policies[cid].decide(t + 1, fb)
        for cid in ids:
            cameras.set_tilt(cid, decided[cid], m.time_s, probs.get(cid, ()))
        actions = decided
    return summary


def run(spec: EpisodeSpec, day: Optional[Day] = None) -> RunSummary:
    return run_episode(day or record_day(spec), spec)


def spec_from_args(args, **over) -> EpisodeSpec:
    """An EpisodeSpec from argparse values of the same names (missing ones keep defaults)."""
    names = EpisodeSpec.__dataclass_fields__
    values = {k: getattr(args, k) for k in names if hasattr(args, k)}
    values.update(over)
    return EpisodeSpec(**values)


def incidents_arg(items: Sequence[str]) -> Tuple[Closure, ...]:
    """``LINK@START_MIN+DURATION_MIN`` (all lanes) -> closures, e.g. ``2-1@300+120``."""
    out = []
    for s in items:
        try:
            link, rest = s.split('@')
            start, dur = rest.split('+')
            out.append(Closure(start_s=float(start) * 60.0, link_id=link, lanes=(),
                               duration_s=float(dur) * 60.0))
        except ValueError:
            raise ValueError(f'incident {s!r}: expected LINK@START_MIN+DURATION_MIN, '
                             'e.g. 2-1@300+120') from None
    return tuple(out)
