"""Node health for ``/diagnostics``: rejected input by cause, the age of each input, the respawn
count, and a level (OK, WARN, ERROR) computed from them.

:class:`Health` is plain Python (no rclpy), so the counting and the level are unit-tested;
``ttcx_core.ros.health.NodeHealth`` is what a node creates once in ``__init__``: it wraps a
:class:`Health`,
logs the first rejection of each cause (the counter keeps the rest) and publishes one
``diagnostic_msgs/DiagnosticStatus`` named ``ttcx <node name>`` on ``/diagnostics`` every second
(on the wall clock, so also while ``/clock`` waits).

Levels: ERROR while the node has an error set (``set_error``); WARN when input was rejected in
the last ``warn_window_s`` seconds or an input with a ``stale_after_s`` has not been heard for
that long (counted from the node's start until it is first heard); OK otherwise.

Keys of the status: ``respawn_count`` (from ``TTCX_RESPAWN_COUNT``, set by the launcher for each
(re)start), ``rejected_total``, ``rejected: <cause>`` per cause, ``<input> messages`` and
``<input> last_age_s`` per input (``never`` before the first), plus any key the node adds.
Causes are short fixed phrases (never ids from the message: a fuzzer would grow the table).
"""

from collections import Counter
import os
import time
from typing import Callable, Dict, Optional, Tuple

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
RESPAWN_ENV = 'TTCX_RESPAWN_COUNT'


def respawn_count(environ=None) -> int:
    """The launcher's count of restarts of this node (0 on the first start or without one)."""
    raw = (os.environ if environ is None else environ).get(RESPAWN_ENV, '0')
    try:
        return max(0, int(raw))
    except ValueError:
        return 0


class Health:
    """Counters and level of one node (no rclpy).

    :param warn_window_s: a rejection keeps the level at WARN this long [s]
    :param clock: monotonic seconds (injected for tests)
    """

    def __init__(self, warn_window_s: float = 10.0, respawns: int = 0,
                 clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.warn_window_s = warn_window_s
        self.respawns = respawns
        self.started = clock()
        self.rejected = Counter()  # cause -> count
        self.last_rejected: Optional[float] = None
        self.inputs: Dict[str, Tuple[Optional[float], int, Optional[float]]] = {}
        self.error = ''

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def reject(self, cause: str) -> bool:
        """Count one rejected input; :return: True the first time of this cause (log it)."""
        first = cause not in self.rejected
        self.rejected[cause] += 1
        self.last_rejected = self.clock()
        return first

    def input(self, name: str, stale_after_s: Optional[float] = None):
        """Declare an input (topic or service) whose age is reported; with ``stale_after_s``
        the level is WARN once it has not been heard for that long."""
        last, n, _ = self.inputs.get(name, (None, 0, None))
        self.inputs[name] = (last, n, stale_after_s)

    def heard(self, name: str):
        """A message (accepted or not) arrived on ``name``."""
        _, n, stale = self.inputs.get(name, (None, 0, None))
        self.inputs[name] = (self.clock(), n + 1, stale)

    @property
    def heard_total(self) -> int:
        """Messages heard on all inputs together (accepted or not)."""
        return sum(n for _, n, _ in self.inputs.values())

    def age(self, name: str) -> Optional[float]:
        last = self.inputs.get(name, (None, 0, None))[0]
        return None if last is None else self.clock() - last

    def set_error(self, reason: str):
        """'' clears it."""
        self.error = reason

    def stale_inputs(self):
        now = self.clock()
        return [name for name, (last, _, stale) in sorted(self.inputs.items())
                if stale is not None and now - (self.started if last is None else last) > stale]

    def level(self) -> Tuple[int, str]:
        """:return: (OK | WARN | ERROR, a one-line reason)."""
        if self.error:
            return ERROR, self.error
        why = []
        if self.last_rejected is not None and \
                self.clock() - self.last_rejected < self.warn_window_s:
            why.append(f'input rejected in the last {self.warn_window_s:g} s')
        stale = self.stale_inputs()
        if stale:
            why.append('no message for a while on ' + ', '.join(stale))
        return (WARN, '; '.join(why)) if why else (OK, 'ok')

    def values(self) -> Dict[str, str]:
        out = {'respawn_count': str(self.respawns), 'rejected_total': str(self.rejected_total),
               'uptime_s': f'{self.clock() - self.started:.1f}'}
        for cause, n in sorted(self.rejected.items()):
            out[f'rejected: {cause}'] = str(n)
        for name, (_, n, _) in sorted(self.inputs.items()):
            age = self.age(name)
            out[f'{name} messages'] = str(n)
            out[f'{name} last_age_s'] = 'never' if age is None else f'{age:.2f}'
        return out
