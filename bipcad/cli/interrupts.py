"""A signal (SIGTERM, SIGHUP, SIGINT) ends a ``bipcad`` run as :class:`Stopped`, raised
where the run is, so that its transaction aborts and nothing half-made is left."""
from __future__ import annotations

import contextlib

__all__ = ["Stopped", "stopping_on_signals"]


class Stopped(BaseException):
    """A signal (SIGTERM, SIGHUP, SIGINT) ended the run; not an ``Exception``, so that no
    ``except Exception`` on the way (a model file's) takes it for a failure of its own.

    Parameters
    ----------
    signum : int
        The signal's number (``signal.SIGTERM`` ...).
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


def _stop(signum, frame):
    raise Stopped(signum)


@contextlib.contextmanager
def stopping_on_signals():
    """Within the block, SIGTERM, SIGHUP and SIGINT raise :class:`Stopped`; the previous
    handlers come back after it. Outside the main thread the handlers are left alone."""
    import signal

    old = {}
    for name in ("SIGTERM", "SIGHUP", "SIGINT"):
        sig = getattr(signal, name, None)
        if sig is None:
            continue
        try:
            old[sig] = signal.signal(sig, _stop)
        except (ValueError, OSError):  # not the main thread: leave the handlers alone
            break
    try:
        yield
    finally:
        for sig, handler in old.items():
            try:
                signal.signal(sig, handler)
            except (ValueError, OSError, TypeError):
                pass
