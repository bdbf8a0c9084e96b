"""CasADi's own warnings kept off the user's terminal.

CasADi prints its warnings (``CasADi - <time> WARNING("...NaN detected...")``) through
Python's ``sys.stderr``.  During planning they are the solver exploring, not news for
the user: the stream is wrapped so that they are dropped (``-v`` leaves the stream as it
is) while everything else passes through unchanged.
"""

from __future__ import annotations

import contextlib
import sys

CASADI_PREFIXES = ("CasADi - ", "NaN detected")


class _Filtered:
    def __init__(self, stream):
        self._stream = stream
        self._inside = False   # within a CasADi message that has not ended its line

    def write(self, text: str) -> int:
        if self._inside or text.lstrip().startswith(CASADI_PREFIXES):
            self._inside = not text.endswith("\n")
            return len(text)
        return self._stream.write(text)

    def __getattr__(self, name):
        return getattr(self._stream, name)


@contextlib.contextmanager
def casadi_warnings_hidden(show: bool = False):
    """Within the block, CasADi's warnings are dropped from stderr (unless ``show``)."""
    if show:
        yield
        return
    old = sys.stderr
    sys.stderr = _Filtered(old)
    try:
        yield
    finally:
        sys.stderr = old
