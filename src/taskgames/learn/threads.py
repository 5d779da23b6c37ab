"""One BLAS thread for the small matrices of this package.

Every matrix here is tiny (K·d × d); OpenBLAS's thread pool then costs more in synchronisation
than it saves — on a loaded 2-core machine a fit ran 6× and a 1000-point GMR 15× slower with it.
"""

from __future__ import annotations

import contextlib
from functools import lru_cache

from threadpoolctl import ThreadpoolController


@lru_cache(maxsize=1)
def _controller() -> ThreadpoolController:
    return ThreadpoolController()  # inspecting the loaded libraries is slow: do it once


def one_blas_thread():
    """Context manager limiting BLAS to one thread (about 5 µs to enter)."""
    try:
        return _controller().limit(limits=1, user_api="blas")
    except Exception:  # noqa: BLE001 - an exotic BLAS must not break prediction
        return contextlib.nullcontext()
