"""The one numba decorator every kernel uses.

cache=True so a second process skips compilation; error_model="numpy" so that
0/0 gives NaN instead of raising inside a parallel loop (kernels guard their
degenerate cases explicitly); fastmath stays off to keep IEEE NaN/inf semantics.
"""

import numba

_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False}


def jit(function=None, *, parallel=False):  # type: ignore[no-untyped-def]
    """numba.njit with the project-wide options."""

    def decorate(f):  # type: ignore[no-untyped-def]
        return numba.njit(parallel=parallel, **_OPTIONS)(f)

    return decorate if function is None else decorate(function)


prange = numba.prange
