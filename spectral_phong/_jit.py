"""The one numba decorator every kernel uses, and the threads that run the parallel ones.

cache=True so a second process skips compilation; error_model="numpy" so that
0/0 gives NaN instead of raising (kernels guard their degenerate cases explicitly);
fastmath stays off to keep IEEE NaN/inf semantics; nogil so that threads run kernels
side by side.

Parallel kernels are serial numba functions that take (worker, workers) last and do
every workers-th of their tasks; ``in_parallel`` calls one on every worker thread. This
rather than numba's parallel=True: the parfor lowering lengthens each kernel's compile,
which a first render waits for, and a Python thread per core costs tens of microseconds
a call.

A cached kernel is keyed by every kernel source, not by its own file alone: numba checks only
the file that defines a function, while our kernels inline helpers from their neighbours, so an
edit to one helper (or an upgrade of the package) would otherwise leave the callers' cached
code in use.
"""

import hashlib
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable

import numba
import numpy as np
from numba.core import caching, cgutils, types
from numba.core.config import DISABLE_JIT
from numba.extending import intrinsic

_PACKAGE = os.path.dirname(os.path.abspath(__file__))


def kernel_sources_digest() -> str:
    """SHA-256 of this module and every module in _kernels/: the source stamp of every cached kernel."""
    digest = hashlib.sha256()
    kernels = os.path.join(_PACKAGE, "_kernels")
    for path in [os.path.abspath(__file__)] + sorted(os.path.join(kernels, name) for name in os.listdir(kernels)
                                                      if name.endswith(".py")):
        with open(path, "rb") as source:
            digest.update(os.path.basename(path).encode() + b"\0" + source.read() + b"\0")
    return digest.hexdigest()


_SOURCES_DIGEST = kernel_sources_digest()


class _StampedByEveryKernelSource:
    """A numba cache locator for this package's files whose source stamp is kernel_sources_digest(): any kernel
    edit invalidates every cached kernel. Files outside the package fall through to numba's own locators."""

    def get_source_stamp(self):  # type: ignore[no-untyped-def]
        return _SOURCES_DIGEST

    @classmethod
    def from_function(cls, py_func, py_file):  # type: ignore[no-untyped-def]
        if not os.path.abspath(py_file).startswith(_PACKAGE + os.sep):
            return None
        return super().from_function(py_func, py_file)


def _numba_class(module, name):  # type: ignore[no-untyped-def]
    """numba's class ``name`` (underscored before numba 0.68)."""
    return getattr(module, name, None) or getattr(module, "_" + name)


_LOCATORS = [type(f"Stamped{name}", (_StampedByEveryKernelSource, _numba_class(caching, name)), {})
             for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")]
_numba_class(caching, "CacheImpl")._locator_classes[:0] = _LOCATORS

_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy", "fastmath": False}


def jit(function=None, *, inline=False, internal=False):  # type: ignore[no-untyped-def]
    """numba.njit with the project-wide options; ``inline`` for small per-pixel helpers whose
    calls (and the reference counting of their array arguments) cost more than their body;
    ``internal`` for a stage that only kernels call, compiled without the wrappers that let
    Python call it (each costs time on a first render)."""

    def decorate(f):  # type: ignore[no-untyped-def]
        wrappers = {"no_cpython_wrapper": True, "no_cfunc_wrapper": True} if internal else {}
        return numba.njit(inline="always" if inline else "never", **_OPTIONS, **wrappers)(f)

    return decorate if function is None else decorate(function)


@intrinsic
def borrowed(typingctx, arrays):  # type: ignore[no-untyped-def]
    """The tuple ``arrays`` with each array's reference count detached (null meminfo), for a kernel's
    own use while its caller holds the arrays. Every array passed to a helper is otherwise
    incref'd and decref'd around the call, atomically: per pixel that cost 5× the tracing on
    one thread, and more with threads sharing the counts (numba's parallel loops do the same
    to the arrays they are given)."""
    if not isinstance(arrays, types.BaseTuple):
        return None

    def detached(context, builder, member, value):  # type: ignore[no-untyped-def]
        """``value`` of type ``member`` with every array's meminfo null, in nested tuples too: an array left counted
        would be released at the end of the kernel's scope without having been retained."""
        if isinstance(member, types.Array):
            array = cgutils.create_struct_proxy(member)(context, builder, value=value)
            array.meminfo = cgutils.get_null_value(array.meminfo.type)
            return array._getvalue()
        if isinstance(member, types.BaseTuple):
            for index, inner in enumerate(member.types):
                value = builder.insert_value(value, detached(context, builder, inner, builder.extract_value(value, index)),
                                             index)
        return value

    def codegen(context, builder, signature, args):  # type: ignore[no-untyped-def]
        return detached(context, builder, arrays, args[0])

    return arrays(arrays), codegen


@intrinsic
def float_bits(typingctx, value):  # type: ignore[no-untyped-def]
    """The IEEE 754 bits of a float64 as a uint64: a reinterpretation, not a conversion."""
    if value != types.float64:
        return None
    return types.uint64(types.float64), lambda context, builder, signature, args: builder.bitcast(
        args[0], context.get_value_type(types.uint64))


@intrinsic
def bits_float(typingctx, bits):  # type: ignore[no-untyped-def]
    """The float64 whose IEEE 754 bits are the uint64 ``bits``."""
    if bits != types.uint64:
        return None
    return types.float64(types.uint64), lambda context, builder, signature, args: builder.bitcast(
        args[0], context.get_value_type(types.float64))


if DISABLE_JIT:  # NUMBA_DISABLE_JIT=1 runs the kernels as Python, where an intrinsic cannot be called: the same
    # operations in numpy (the coverage and debugging run of the kernels).
    def borrowed(arrays):  # type: ignore[no-redef]
        return arrays

    def float_bits(value):  # type: ignore[no-redef]
        return np.float64(value).view(np.uint64)

    def bits_float(bits):  # type: ignore[no-redef]
        return np.uint64(bits).view(np.float64)


# Threads of in_parallel: NUMBA_NUM_THREADS where set, else one per core this process may use.
_workers = int(os.environ.get("NUMBA_NUM_THREADS") or len(os.sched_getaffinity(0)))

# Parallel kernels split their work into this many tasks: enough to balance a few dozen
# threads, few enough that each task's scratch arrays (allocated once per task, not per
# item) cost nothing. Heavy per-pixel work is dealt to the tasks in round-robin blocks
# (balance); light work in one contiguous span per task (locality).
PARALLEL_TASKS = 64

_pool: ThreadPoolExecutor | None = None
_pool_lock = threading.Lock()


def workers() -> int:
    """The threads in_threads and in_parallel run on."""
    return _workers


def set_workers(count: int) -> None:
    """Run on ``count`` threads from now on: a Dask worker forked from a process that had chosen its
    count sets its own share of the cores. The thread pool is made anew (a forked child has none)."""
    global _workers, _pool
    with _pool_lock:
        _workers, _pool = max(1, int(count)), None


def in_threads(work: Callable[[int], None]) -> None:
    """work(worker) for worker 0 … workers() − 1 at once, worker 0 on this thread; returns when all are
    done and raises the first worker's exception (a worker that fails should tell the others to stop)."""
    global _pool
    count = _workers
    if count == 1:
        work(0)
        return
    with _pool_lock:
        if _pool is None:
            _pool = ThreadPoolExecutor(count - 1, thread_name_prefix="spectral_phong")
        pool = _pool
    others = [pool.submit(work, worker) for worker in range(1, count)]
    try:
        work(0)
    finally:
        for other in others:
            other.result()


def in_parallel(kernel: Callable[..., None], *args: Any) -> None:
    """kernel(*args, worker, workers()) on every worker thread at once."""
    count = _workers
    in_threads(lambda worker: kernel(*args, worker, count))


def serially(kernel: Callable[..., None], *args: Any) -> None:
    """kernel(*args, 0, 1) on this thread: for callers that are themselves one of several threads."""
    kernel(*args, 0, 1)


@jit(inline=True)
def span(worker, workers, n):  # type: ignore[no-untyped-def]
    """Worker's contiguous share [first, stop) of n items."""
    return worker * n // workers, (worker + 1) * n // workers
