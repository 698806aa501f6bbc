"""Stopping a training run at a step with a checkpoint when it is asked to stop (SIGTERM from a job scheduler or
from a sweep's driver, Ctrl-C), so that ``--resume`` continues from the very step it stopped at rather than
from its last periodic checkpoint: up to ``save_every`` steps (an ordering cell of the ``cpu-paper`` study:
3000 steps, ≈ 11 min) are no longer trained twice.

A signal that arrives while a step is trained, logged, validated or saved is deferred: the step completes,
the trainer saves a checkpoint, and the signal is then delivered to whatever handled it before (the CLI's,
which raises; the default, which ends the process), so every caller sees the stop it saw before. A signal
during an evaluation's rollouts (minutes) interrupts them (``Interrupted`` unwinds them, closing their
environments); the trainer keeps the step without that evaluation, which a resumed run runs first. A second
signal while the first waits is delivered at once. Signals the process ignores stay ignored. Handlers can
only be installed from the main thread; elsewhere (and in multi-process training, whose ranks must stop at the
same step) nothing is deferred.
"""

from __future__ import annotations

import contextlib
import signal
import threading

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
DELIVER, DEFER, INTERRUPT = "deliver", "defer", "interrupt"  # what a first signal does, by stretch


class Interrupted(BaseException):
    """Raised by a stop inside ``stop.interrupting()``; a BaseException, as KeyboardInterrupt, so that no
    ``except Exception`` on the way swallows it. The signal waits (``requested``) for the caller to deliver it.
    """


class StopRequest:
    """A context that installs the deferring handlers (``with StopRequest() as stop``) and restores the previous
    ones on exit; ``with stop.deferred():`` around each optimiser step, then ``if stop.requested: ...``.
    """

    def __init__(self, enabled: bool = True):
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.signum: int | None = None  # the signal waiting for the step to end
        self._previous: dict[int, object] = {}
        self._mode = DELIVER

    @property
    def requested(self) -> bool:
        return self.signum is not None

    def __enter__(self) -> StopRequest:
        if self.enabled:
            for signum in STOP_SIGNALS:
                previous = signal.getsignal(signum)
                if previous not in (signal.SIG_IGN, None):  # None: installed from C; leave it alone
                    self._previous[signum] = previous
                    signal.signal(signum, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()

    @contextlib.contextmanager
    def deferred(self):
        """A stop asked for inside waits (``requested``) for the caller to act on it."""
        with self._mode_set(DEFER):
            yield

    @contextlib.contextmanager
    def interrupting(self):
        """A stretch that a stop cuts short by raising ``Interrupted`` (an evaluation's minutes of rollouts)."""
        with self._mode_set(INTERRUPT):
            yield

    @contextlib.contextmanager
    def _mode_set(self, mode: str):
        before, self._mode = self._mode, mode
        try:
            yield
        finally:
            self._mode = before

    def deliver(self) -> None:
        """Hand the waiting signal to its previous handler (which raises or ends the process, as it would have)."""
        signum, self.signum = self.signum, None
        if signum is None:
            return
        signal.signal(signum, self._previous[signum])
        try:
            signal.raise_signal(signum)
        finally:  # a previous handler that neither raised nor ended the process: keep deferring
            signal.signal(signum, self._handle)

    def _handle(self, signum, frame) -> None:
        first, self.signum = self.signum is None, signum
        if first and self._mode == DEFER:
            return
        if first and self._mode == INTERRUPT:
            raise Interrupted(signum)
        self.deliver()
