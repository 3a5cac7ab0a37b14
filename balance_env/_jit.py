"""The package's Numba settings, in one place.

:data:`njit` is ``numba.njit(cache=True, error_model="numpy")``: compiled functions are
cached on disk (in ``__pycache__/`` next to the sources), and a division by zero gives
inf/NaN as NumPy would instead of raising.

**Cache invalidation across modules.**  Numba keys a cached function on its own source
file only, not on the compiled functions it calls in other modules (``phase2``'s kernel
calls ``wls.wls_kernel`` and ``kinematics.rotation_error``).  Editing ``wls.py`` alone
would leave ``phase2``'s cached machine code stale.  So, once per process, a fingerprint
of every module here that holds kernels is compared with the one stored beside the
cache; when they differ, this package's cache files are deleted and the kernels are
compiled afresh (about 13 s).  A read-only install (Numba then caches in its user
directory) is left alone: its sources do not change under it.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import numba

__all__ = ["njit", "KERNEL_MODULES", "BoundViews"]

#: The modules of this package that define compiled functions.
KERNEL_MODULES = ("estimates", "kinematics", "phase1", "phase2", "sensors", "sim", "support", "wls", "_jit")

_HERE = Path(__file__).resolve().parent
_STAMP = "numba-sources.sha1"


def sources_fingerprint() -> str:
    h = hashlib.sha1(numba.__version__.encode())
    for name in KERNEL_MODULES:
        h.update((_HERE / f"{name}.py").read_bytes())
    return h.hexdigest()


def check_cache(cache_dir: Path | None = None) -> bool:
    """Delete the package's Numba cache files if any kernel module changed since they
    were written; returns whether it deleted them."""
    cache_dir = _HERE / "__pycache__" if cache_dir is None else Path(cache_dir)
    try:
        fingerprint = sources_fingerprint()
        stamp = cache_dir / _STAMP
        if stamp.is_file() and stamp.read_text().strip() == fingerprint:
            return False
        cache_dir.mkdir(exist_ok=True)
        stale = [p for p in cache_dir.iterdir() if p.suffix in (".nbi", ".nbc")]
        for p in stale:
            p.unlink(missing_ok=True)
        tmp = cache_dir / f"{_STAMP}.{os.getpid()}.tmp"
        tmp.write_text(fingerprint)
        tmp.replace(stamp)
        return bool(stale)
    except OSError:  # not writable: Numba caches elsewhere, and nothing here changes
        return False


check_cache()

njit = functools.partial(numba.njit, cache=True, error_model="numpy")


class BoundViews:
    """For objects that keep views of their own buffers for the compiled path (made once
    by ``_bind``, named in ``_VIEWS``): a copy or a pickle drops those views and makes
    them afresh for its own buffers, instead of keeping copies that nothing updates."""

    _VIEWS: tuple[str, ...] = ()

    def _bind(self) -> None:
        raise NotImplementedError

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()
