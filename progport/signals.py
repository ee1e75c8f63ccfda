"""SIGINT and SIGTERM handled alike: both end up as ``KeyboardInterrupt`` on the main thread.

SIGTERM is what ``timeout``, Slurm and ``docker stop`` send; by default it kills Python at once,
skipping every ``except KeyboardInterrupt`` / ``finally`` that saves work (the trainer's checkpoint,
the atomic writes' temp-file cleanup, the demos pool shutdown). Here it raises ``Terminated``, a
``KeyboardInterrupt`` subclass, so all those paths run for it as they do for Ctrl-C.

- ``interrupts_alike()``: for a whole command (``progport.cli.main``): either signal raises at once.
- ``GracefulStop``: for loops that finish their current step first (the trainer): the first signal
  sets a flag, a second one raises, except inside ``protect()`` (around checkpoint writes).
- ``last_signal()`` / ``exit_status()``: which signal interrupted the process, and its shell exit
  status 128 + signum (130 for SIGINT, 143 for SIGTERM), for the CLI's exit code.

A signal whose handler is ``SIG_IGN`` when a block is entered (``nohup``, background jobs) stays
ignored. Handlers are installed on the main thread only; elsewhere the blocks do nothing.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)
_last: int | None = None


class Terminated(KeyboardInterrupt):
    """The ``KeyboardInterrupt`` raised for SIGTERM."""

    signum = signal.SIGTERM


def interrupt(signum: int) -> KeyboardInterrupt:
    """The exception that stands for ``signum``: ``Terminated`` for SIGTERM, else ``KeyboardInterrupt``."""
    return Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


def last_signal() -> int | None:
    """The last SIGINT or SIGTERM a handler of this module received in this process (None if none)."""
    return _last


def exit_status(error: BaseException | None = None) -> int:
    """Shell status of an interrupted process: 143 if SIGTERM (or ``error`` is ``Terminated``), else 130."""
    if isinstance(error, Terminated) or (error is None and _last == signal.SIGTERM):
        return 128 + signal.SIGTERM
    return 128 + signal.SIGINT


def signal_name(status: int) -> str:
    """``SIGTERM`` for 143, ``SIGINT`` otherwise (for the CLI's one-line message)."""
    return "SIGTERM" if status == 128 + signal.SIGTERM else "SIGINT"


def _record(signum: int) -> None:
    global _last
    _last = signum


@contextmanager
def _installed(handler: Callable[[int, FrameType | None], Any]) -> Iterator[None]:
    """``handler`` for SIGINT and SIGTERM within the block (main thread only; ignored signals stay so)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.getsignal(signum) for signum in SIGNALS}
    for signum, old in previous.items():
        if old is not signal.SIG_IGN:
            signal.signal(signum, handler)
    try:
        yield
    finally:
        for signum, old in previous.items():
            if old is not signal.SIG_IGN:
                signal.signal(signum, old if old is not None else signal.SIG_DFL)


def kept_handlers() -> Callable[[], None]:
    """A function that puts back this process's SIGINT and SIGTERM handlers as they are now (main
    thread only). ``ray.init`` replaces SIGTERM's with abseil's failure handler, which aborts the
    process (SIGABRT) 3 seconds later, so a driver stopping its workers cleanly died with -6, not 143."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = {signum: signal.getsignal(signum) for signum in SIGNALS}

    def restore() -> None:
        for signum, handler in previous.items():
            signal.signal(signum, handler if handler is not None else signal.SIG_DFL)

    return restore


def _raise_now(signum: int, frame: FrameType | None) -> None:
    _record(signum)
    raise interrupt(signum)


@contextmanager
def interrupts_alike() -> Iterator[None]:
    """Within the block SIGTERM raises ``Terminated`` and SIGINT ``KeyboardInterrupt``, immediately."""
    with _installed(_raise_now):
        yield


class GracefulStop:
    """First SIGINT/SIGTERM: ``requested`` is set (checked between steps); a second one raises now."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self.writing = False

    @property
    def requested(self) -> bool:
        """Whether a stop was asked for."""
        return self.signum is not None

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        _record(signum)
        if self.requested and not self.writing:
            raise interrupt(signum)
        if self.signum is None:
            self.signum = signum

    def interrupt(self) -> KeyboardInterrupt:
        """The exception to raise once the current step is done (``Terminated`` after SIGTERM)."""
        return interrupt(self.signum if self.signum is not None else signal.SIGINT)

    @contextmanager
    def installed(self) -> Iterator[GracefulStop]:
        """Install the handler for SIGINT and SIGTERM for the duration of the block."""
        with _installed(self._handle):
            yield self

    @contextmanager
    def protect(self) -> Iterator[None]:
        """Within the block every further signal is deferred (used around checkpoint writes)."""
        self.writing = True
        try:
            yield
        finally:
            self.writing = False
