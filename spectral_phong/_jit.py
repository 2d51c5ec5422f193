"""The one numba decorator every kernel uses.

cache=True so a second process skips compilation; error_model="numpy" so that
0/0 gives NaN instead of raising inside a parallel loop (kernels guard their
degenerate cases explicitly); fastmath stays off to keep IEEE NaN/inf semantics.
"""

import numba

_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False}


def jit(function=None, *, parallel=False, inline=False):  # type: ignore[no-untyped-def]
    """numba.njit with the project-wide options; ``inline`` for small per-pixel helpers whose
    calls (and the reference counting of their array arguments) cost more than their body."""

    def decorate(f):  # type: ignore[no-untyped-def]
        return numba.njit(parallel=parallel, inline="always" if inline else "never", **_OPTIONS)(f)

    return decorate if function is None else decorate(function)


prange = numba.prange

# Parallel kernels split their work into this many tasks: enough to balance a few dozen
# threads, few enough that each task's scratch arrays (allocated once per task, not per
# item) cost nothing; per-item allocation made the threads contend on the allocator and
# reference counts. Heavy per-pixel work is dealt to the tasks in round-robin blocks
# (balance); light work in one contiguous span per task (locality).
PARALLEL_TASKS = 64
