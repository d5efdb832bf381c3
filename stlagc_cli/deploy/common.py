"""What the agent and plant processes share: the checked scenario, heartbeats, deadlines."""

from __future__ import annotations

import threading
import time

from ..diagnostics import StlagcError
from . import wire

#: Seconds between two heartbeats on a status key.
HEARTBEAT = 0.1
#: A process whose status key is silent this long [s, wall clock] is taken as gone.
STATUS_TIMEOUT = 1.0


def checked(spec, sets):
    """The check of ``spec``; its errors raised as a ``StlagcError`` (nothing runs on a failed check)."""
    from ..pipeline import check

    result = check(spec, sets)
    if not result.ok:
        from ..diagnostics import Severity

        raise StlagcError([d for d in result.diagnostics if d.severity is Severity.ERROR])
    return result


class Heartbeat:
    """A thread publishing ``status`` (a list of the values of :data:`wire.STATUS_FIELDS`,
    changed in place by the owner) every :data:`HEARTBEAT` seconds."""

    def __init__(self, publisher, agent: int, status: list):
        self.publisher, self.agent, self.status = publisher, agent, status
        self.stop = threading.Event()
        self.count = 0
        self.thread = threading.Thread(target=self._beat, daemon=True)
        self.thread.start()

    def beat(self, t: float = 0.0) -> None:
        self.count += 1
        self.publisher.put(wire.encode(self.agent, t, self.count, self.status))

    def _beat(self) -> None:
        while not self.stop.is_set():
            try:
                self.beat()
            except Exception:  # the session closed under us: the owner is shutting down
                return
            self.stop.wait(HEARTBEAT)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(timeout=1.0)


def deadline(seconds: float) -> float:
    """The wall-clock instant ``seconds`` from now (``time.monotonic``)."""
    return time.monotonic() + seconds
