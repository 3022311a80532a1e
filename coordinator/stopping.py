"""SIGINT and SIGTERM while runs are driven: one clean way to stop, whichever came.

Ctrl-C (SIGINT) and SIGTERM (``kill``, a service manager, a container stopping) end
``robofarm run``, ``resume`` and ``coordinator`` the way KeyboardInterrupt ends Python code:
what is in flight unwinds, the coordinator releases its lease in its ``finally`` (the run
can be resumed at once, not after the lease expires), the dispatcher cancels its tasks and
shuts Ray down, and the command prints one line and exits with 128 + the signal's number,
as a shell reports a process that signal ended. Left alone, SIGTERM would kill an
in-process (``--local``) run outright, its lease held until it expires, and under Ray it
would run the handler ``ray.init`` installs (``sys.exit``) after Ray's C++ failure handler
printed a stack dump.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)

_received: int | None = None


class Stopped(KeyboardInterrupt):
    """Driving was stopped by ``signum``; ``runs`` were being driven, each left resumable."""

    def __init__(self, signum: int, runs: Sequence[int] = ()) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum
        self.runs = tuple(runs)

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


def received() -> int | None:
    """The signal that started stopping this process, if one did."""
    return _received


def stopped(runs: Sequence[int], interrupt: KeyboardInterrupt | None = None) -> Stopped:
    """The ``Stopped`` of ``interrupt``, caught while driving ``runs``: its signal if it
    names one, else the one the handler recorded, else SIGINT (Python's own handler)."""
    if isinstance(interrupt, Stopped):
        return Stopped(interrupt.signum, runs)
    return Stopped(_received if _received is not None else signal.SIGINT, runs)


def _handler(signum: int, _frame: FrameType | None) -> None:
    global _received
    if _received is not None:
        return  # stopping already: let the lease release and Ray's shutdown finish
    _received = signum
    raise KeyboardInterrupt


def is_handler(handler: object) -> bool:
    """Whether ``handler`` (from ``signal.getsignal``) is this module's."""
    return handler is _handler


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """While inside, the first SIGINT or SIGTERM raises KeyboardInterrupt in the main thread
    (where Python runs signal handlers), and later ones are ignored so that the clean-up
    they would interrupt completes (SIGKILL still ends the process at once). Off the main
    thread (``robofarm serve``'s coordinator) it does nothing: that process's own handlers
    stop it. ``ray.init`` replaces the SIGTERM handler; ``RayDispatcher`` puts this one back.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {sig: signal.signal(sig, _handler) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)
