"""Frames and camera states of one camera, in the order of their stamps (pure Python).

The twin publishes a camera's frames and its states on two topics, so a detector node may take a
frame before the state that precedes it (a slew, a new orientation) or after the one that follows
it: the same seed would then count differently from run to run. :class:`StampOrder` puts them
back in stamp order. It relies on what one DDS writer guarantees: the frames arrive in their
stamp order, and so do the states. A frame is released once a state stamped after it has arrived
(every state up to the frame's stamp has arrived then, the states being in order); a state is
applied just before the first frame stamped at or after it (every frame before it has been
released then, the frames being in order). A frame waits at most until the next state; the twin
publishes one per camera at the end of every step, after that step's frames.
"""

from collections import deque
import math
from typing import Any, List, Tuple

FRAME, STATE = 'frame', 'state'


class StampOrder:
    """Release frames and states in stamp order (see the module docstring)."""

    def __init__(self):
        self.frames = deque()  # (stamp, item), in arrival = stamp order
        self.states = deque()
        self.horizon = -math.inf  # the newest state stamp heard [s]

    def frame(self, stamp: float, item: Any) -> List[Tuple[str, Any]]:
        """A frame stamped ``stamp`` [s]; :return: [(FRAME | STATE, item)] to apply now, in
        order."""
        self.frames.append((stamp, item))
        return self._drain()

    def state(self, stamp: float, item: Any) -> List[Tuple[str, Any]]:
        """A camera state stamped ``stamp`` [s]; :return: what to apply now, in order."""
        self.states.append((stamp, item))
        self.horizon = max(self.horizon, stamp)
        return self._drain()

    def pending(self) -> int:
        """Frames waiting for a later state."""
        return len(self.frames)

    def _drain(self) -> List[Tuple[str, Any]]:
        out = []
        while self.frames and self.frames[0][0] < self.horizon:
            t, f = self.frames.popleft()
            while self.states and self.states[0][0] <= t:
                out.append((STATE, self.states.popleft()[1]))
            out.append((FRAME, f))
        return out
