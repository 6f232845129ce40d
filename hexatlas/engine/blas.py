"""One BLAS thread while the engine computes.

The engine solves many small dense systems (3 x 3 to ~150 x 150), where a multithreaded BLAS
only adds overhead: on this project's 2-core machine a snap path took 5-10 % longer with
OpenBLAS's two threads.  This module, imported first by hexatlas' own import, sets
OPENBLAS_NUM_THREADS (and OMP_, MKL_) to 1 unless the user set one, which works when
hexatlas is imported before numpy (the CLI, the sweep's workers).  A program that imported
numpy first has its BLAS threads already started; `single_threaded` then limits them to
one for the duration of the call (threadpoolctl), and gives them back afterwards.  A user
who set one of the variables keeps what they asked for.
"""
from __future__ import annotations

import functools
import os

__all__ = ["single_threaded", "blas_limiter", "BLAS_THREADS_VARS", "USER_SET_BLAS_THREADS"]

BLAS_THREADS_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: whether the user set one of the variables (then nothing here changes the threads)
USER_SET_BLAS_THREADS = any(v in os.environ for v in BLAS_THREADS_VARS)
for _v in BLAS_THREADS_VARS:
    os.environ.setdefault(_v, "1")


@functools.cache
def blas_limiter():
    """The threadpoolctl controller of the loaded BLAS libraries that run more than one
    thread, or None when there is nothing to limit (decided once per process, after
    scipy.linalg, which the engine uses, has loaded its own BLAS)."""
    if USER_SET_BLAS_THREADS:
        return None
    import scipy.linalg  # noqa: F401  (its BLAS is one of those to limit)
    from threadpoolctl import ThreadpoolController
    found = ThreadpoolController().select(user_api="blas")
    return found if any(lib.num_threads > 1 for lib in found.lib_controllers) else None


def single_threaded(fn):
    """`fn` run with the BLAS limited to one thread (see the module docstring)."""
    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        ctl = blas_limiter()
        if ctl is None:
            return fn(*args, **kwargs)
        with ctl.limit(limits=1):
            return fn(*args, **kwargs)
    return wrapper
