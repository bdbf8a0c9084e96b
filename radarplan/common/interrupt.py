"""Ctrl-C and SIGTERM that stop a command within a second or two, whatever it is doing.

Python runs signal handlers only between bytecodes of the main thread, and building or
solving an NLP keeps the main thread in compiled code for seconds.  The C-level handler
still writes the signal's number to a wake-up socket at once, and CasADi releases the
GIL while it works, so a watcher thread hears the signal immediately: it sets ``STOP``
(the planner's iteration callback then asks IPOPT to stop, and the planner raises
``Interrupted`` between stages), runs the command's own clean-up, and if the command has
not ended within the grace period, ends the process.  A second signal ends it at once.
Outputs being moved into place (``critical()``) are let finish first.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import socket
import sys
import threading
from collections.abc import Callable

from radarplan.common.exit_codes import ExitCode

STOP = threading.Event()
_received: list[int] = []   # the exit code of the signal that set STOP
_critical = threading.Lock()
GRACE_S = 1.5
EXIT_BY_SIGNAL = {signal.SIGINT: ExitCode.INTERRUPTED, signal.SIGTERM: 128 + signal.SIGTERM}


class Interrupted(Exception):
    """The user asked the command to stop."""


def exit_code() -> int:
    """What the command exits with after a signal stopped it (128 + the signal)."""
    return _received[0] if _received else EXIT_BY_SIGNAL[signal.SIGINT]


@contextlib.contextmanager
def critical():
    """A stretch (moving finished outputs in) that a forced exit waits for."""
    with _critical:
        yield


def _end_children() -> None:
    """Worker processes (the planner's pools) end with the command: an exit that skips
    clean-up would leave them planning on, orphaned, holding the command's output open."""
    for child in multiprocessing.active_children():
        with contextlib.suppress(Exception):
            child.kill()


@contextlib.contextmanager
def interruptible(on_signal: Callable[[], None] | None = None):
    """Within this block, SIGINT and SIGTERM stop the command as described above."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    STOP.clear()
    _received.clear()
    reader, writer = socket.socketpair()
    writer.setblocking(False)
    done = threading.Event()
    previous = {s: signal.signal(s, lambda *_: None) for s in EXIT_BY_SIGNAL}
    old_fd = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)

    def watch():
        while True:
            data = reader.recv(1)
            if not data or done.is_set():
                return
            code = EXIT_BY_SIGNAL.get(signal.Signals(data[0]))
            if code is None:
                continue
            if STOP.is_set():
                _end_children()
                os._exit(code)
            _received[:] = [code]
            STOP.set()
            if on_signal is not None:
                on_signal()
            if done.wait(GRACE_S):
                return
            with _critical:
                sys.stderr.write("interrupted\n")
                sys.stderr.flush()
                _end_children()
                os._exit(code)

    watcher = threading.Thread(target=watch, name="radarplan-interrupt", daemon=True)
    watcher.start()
    try:
        yield
    finally:
        done.set()
        signal.set_wakeup_fd(old_fd)
        for s, handler in previous.items():
            signal.signal(s, handler)
        with contextlib.suppress(OSError):
            writer.send(b"\0")
        writer.close()
        watcher.join(timeout=1.0)
        reader.close()
