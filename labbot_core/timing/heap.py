"""Keep the garbage collector's pauses out of the real-time loop.

A full collection stops every thread of the process while it walks the whole
heap: 44 ms on this 2-core machine with the simulated lab built (about 166 000
tracked objects), 121 ms with the machine loaded. The drives' RPDO deadline is
100 ms and the host's TPDO deadline 50 ms, so one such pause in the middle of
a move stops the wheels (a real drive does the same on a stalled host).

Almost every object is built at start-up and lives as long as the robot, so
:func:`freeze_heap` collects once before the real-time loop starts and moves
what survives to CPython's permanent generation (:func:`gc.freeze`): later
collections walk only what was made since, and stay short. :func:`thaw_heap`
undoes it when the last real-time robot of the process closes, so a process
that builds many robots (tests) can still reclaim them.
"""

from __future__ import annotations

import gc
import threading

__all__ = ["freeze_heap", "thaw_heap"]

_lock = threading.Lock()
_holders = 0


def freeze_heap() -> int:
    """Collect, then freeze what is left; returns the number of objects frozen."""
    global _holders
    with _lock:
        _holders += 1
        gc.collect()
        gc.freeze()
        return gc.get_freeze_count()


def thaw_heap() -> None:
    """Give one freeze back; the last one returns the frozen objects to the collector."""
    global _holders
    with _lock:
        if _holders == 0:
            return
        _holders -= 1
        if _holders == 0:
            gc.unfreeze()
