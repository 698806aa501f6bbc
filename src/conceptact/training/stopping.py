"""Stopping a training run at a step with a checkpoint when it is asked to stop (SIGTERM from a job scheduler or
from a sweep's driver, Ctrl-C), so that ``--resume`` continues from the very step it stopped at rather than
from its last periodic checkpoint: up to ``save_every`` steps (an ordering cell of the ``cpu-paper`` study:
3000 steps, ≈ 11 min) are no longer trained twice.

A signal that arrives while a step is trained, logged, validated or saved is deferred: the step completes
(with the evaluation due at it, if one is: a run resumed past it would skip it), the trainer saves a
checkpoint, and the signal is then delivered to whatever handled it before (the CLI's, which raises; the
default, which ends the process), so every caller sees the stop it saw before. A signal during an
evaluation's rollouts (minutes), or a second one while the first waits, is delivered at once, as it was.
Signals the process ignores stay ignored. Handlers can only be installed from the main thread; elsewhere (and
in multi-process training, whose ranks must stop at the same step) nothing is deferred.
"""

from __future__ import annotations

import contextlib
import signal
import threading

STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)


class StopRequest:
    """A context that installs the deferring handlers (``with StopRequest() as stop``) and restores the previous
    ones on exit; ``with stop.deferred():`` around each optimiser step, then ``if stop.requested: ...``.
    """

    def __init__(self, enabled: bool = True):
        self.enabled = enabled and threading.current_thread() is threading.main_thread()
        self.signum: int | None = None  # the signal waiting for the step to end
        self._previous: dict[int, object] = {}
        self._deferring = False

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
        with self._deferring_set(True):
            yield

    @contextlib.contextmanager
    def not_deferred(self):
        """Inside ``deferred``: a stretch that a stop interrupts at once (an evaluation's minutes of rollouts)."""
        with self._deferring_set(False):
            yield

    @contextlib.contextmanager
    def _deferring_set(self, value: bool):
        before, self._deferring = self._deferring, value
        try:
            yield
        finally:
            self._deferring = before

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
        if self._deferring and self.signum is None:
            self.signum = signum
            return
        self.signum = signum
        self.deliver()
