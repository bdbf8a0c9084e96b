"""Built NLP solvers kept by structure, to be re-solved with other values.

Two problems whose transcriptions have the same ``structure_key`` (the same meshes,
rows and nonlinear functions, every constant in those functions included) differ only
in what a built NLP takes at call time: bounds, fixed parameter values and the initial
point.  The second is then solved on the first one's solver, with no build.  Anything
baked into a function (a radar site that is a constant rather than a fixed parameter,
another RCS table, another mesh) changes the key, so a stale solver is never used.
"""

from __future__ import annotations

from collections import OrderedDict


class SolverCache:
    """The last ``size`` built solvers, least recently used dropped first.  One process
    at a time: IPOPT with MUMPS is not thread-safe, so share a cache within a process
    (stages, candidates, sweep points, re-plans), never across threads."""

    def __init__(self, size: int = 8):
        if size < 1:
            raise ValueError("a solver cache holds at least one solver")
        self.size = size
        self.hits = self.misses = 0
        self._entries: OrderedDict = OrderedDict()

    def __len__(self) -> int:
        return len(self._entries)

    def get(self, key):
        entry = self._entries.get(key)
        if entry is None:
            self.misses += 1
            return None
        self.hits += 1
        self._entries.move_to_end(key)
        return entry

    def put(self, key, transcription) -> None:
        self._entries[key] = transcription
        self._entries.move_to_end(key)
        while len(self._entries) > self.size:
            self._entries.popitem(last=False)
