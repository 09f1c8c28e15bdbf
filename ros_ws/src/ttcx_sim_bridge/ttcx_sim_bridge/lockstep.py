"""The bridge's stepping loop as a pure state machine (no rclpy, no clock of its own).

The bridge node calls :meth:`Lockstep.poll` from its timer with the wall time and learns whether
to take a step, finish, or wait; it reports each step it published (:meth:`Lockstep.stepped`)
and each controller decision (:meth:`Lockstep.decide`). The states:

- ``startup`` (lockstep): until every peer is connected or ``startup_timeout_s`` passed;
- ``wait``: after step t, until every expected controller decided step t + 1 (or
  ``timeout_s`` passed: counted as a lockstep timeout, those cameras keep their orientation)
  and at least ``min_step_s`` went by since step t began;
- ``final``: after the last step, until the controllers decided on its fused state (or
  ``timeout_s``): by then that state has reached every subscriber, so the graph loses no step;
- ``held``: ready, but a *hold* forbids the next step (see below);
- ``run``: take the next step now (``free_run`` mode stays here: the timer paces it).

A hold (``hold=True``) is for test harnesses that must act on the run at given steps and must
not race it (the fault drill kills a node at step k and waits until it is back; the fuzzer waits
until its garbage was answered): the bridge publishes no step with an index >= the last
:meth:`Lockstep.hold_before` value, and after its last step (index N - 1) it does not exit while
that value is <= N. Holds only open (a lower value than the one known is ignored), so a message
arriving late cannot stall a run. Time spent held is not a lockstep timeout.
"""

from dataclasses import dataclass
from typing import Iterable, NamedTuple, Optional

IDLE, STEP, FINISH = 'idle', 'step', 'finish'


@dataclass(frozen=True)
class LockstepConfig:
    """:param lockstep: wait for the controllers each step (false: free run, paced by the
    caller's timer)
    :param timeout_s: wall seconds to wait for the controllers' decisions each step
    :param min_step_s: at least this many wall seconds per step
    :param startup_timeout_s: wall seconds to wait for the peers before step 0
    :param hold: obey :meth:`Lockstep.hold_before` (no step until a hold lets it)
    """

    lockstep: bool = True
    timeout_s: float = 5.0
    min_step_s: float = 0.0
    startup_timeout_s: float = 60.0
    hold: bool = False

    def __post_init__(self):
        for name in ('timeout_s', 'min_step_s', 'startup_timeout_s'):
            v = getattr(self, name)
            if not (v >= 0.0 and v < float('inf')):
                raise ValueError(f'{name} must be a finite number >= 0, not {v!r}')


class Tick(NamedTuple):
    """What :meth:`Lockstep.poll` tells the caller: ``action`` is IDLE, STEP or FINISH;
    ``warning`` a line to log (or None)."""

    action: str
    warning: Optional[str] = None


class Lockstep:
    """The loop of one run. ``expected``: the camera ids whose decisions a step waits for."""

    def __init__(self, config: LockstepConfig, expected: Iterable[str], now: float):
        self.config = config
        self.expected = list(expected)
        self.state = 'startup' if config.lockstep else 'run'
        self.deadline = now + config.startup_timeout_s
        self.not_before = now
        self.decided = set()
        self.timeouts = 0  # steps taken without every decision
        self.next_step = 0  # index of the step the bridge takes next (N after the last)
        self.finished = False  # the last step was published
        self.hold_at = 0 if config.hold else None
        self.step_began = None

    # -- inputs ----------------------------------------------------------------------------
    def hold_before(self, step: int):
        """Let the bridge publish the steps before index ``step`` (and exit after its last
        step only once ``step`` is past it). Ignored without ``hold`` or when lower than the
        hold already known."""
        if self.hold_at is not None and step > self.hold_at:
            self.hold_at = int(step)

    def decide(self, camera: str) -> bool:
        """A well-formed decision of ``camera`` for the step being decided. :return: True when
        it completes the expected set (the step's last decision)."""
        complete_before = set(self.expected) <= self.decided
        self.decided.add(camera)
        return not complete_before and set(self.expected) <= self.decided

    def stepped(self, now: float, finished: bool):
        """The bridge published step ``next_step`` (``finished``: it was the last)."""
        self.next_step += 1
        self.finished = finished
        self.decided = set()
        if not self.config.lockstep:
            self.state = 'closing' if finished else 'run'
            return
        self.state = 'final' if finished else 'wait'
        self.deadline = now + self.config.timeout_s
        began = self.step_began if self.step_began is not None else now
        self.not_before = began + self.config.min_step_s

    # -- the loop --------------------------------------------------------------------------
    def missing(self):
        return [c for c in self.expected if c not in self.decided]

    def held(self) -> bool:
        return self.hold_at is not None and self.next_step >= self.hold_at

    def poll(self, now: float, peers_ready: bool = True) -> Tick:
        warning = None
        if self.state == 'startup':
            if not peers_ready and now <= self.deadline:
                return Tick(IDLE)
            if not peers_ready:
                warning = ('startup_timeout_s passed before every controller connected; '
                           'starting anyway')
            self.state = 'held'
        elif self.state == 'wait':
            missing = self.missing()
            if missing and now < self.deadline:
                return Tick(IDLE)
            if not missing and now < self.not_before:
                return Tick(IDLE)
            if missing:
                self.timeouts += 1
                warning = (f'step {self.next_step}: no decision from cameras {missing} within '
                           'lockstep_timeout_s; they keep their orientation')
            self.state = 'held'
        elif self.state == 'final':
            if self.missing() and now <= self.deadline:
                return Tick(IDLE)
            self.state = 'closing'
        if self.state in ('held', 'closing'):
            if self.held():
                return Tick(IDLE, warning)
            if self.state == 'closing':
                self.state = 'done'
                return Tick(FINISH, warning)
            self.state = 'run'
        if self.state == 'run':
            self.step_began = now
            return Tick(STEP, warning)
        return Tick(IDLE, warning)  # done: the caller has been told to finish
