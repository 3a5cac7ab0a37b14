"""Checking user-given options: the small frozen option dataclasses (push and world
configs) built from dicts, and the number checks every constructor shares.

Every check raises a :mod:`balance_env.errors` class whose message names the option,
the bad value and what is allowed.  Real numbers may be Python or NumPy reals
(``np.float32(0.01)`` is fine); booleans are refused (``True`` is not 1 s).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, TypeVar

import numpy as np

from .errors import BalanceEnvTypeError, BalanceEnvValueError

T = TypeVar("T")

__all__ = ["from_dict", "real", "real_range", "positive_int", "finite_vector"]


def from_dict(cls: type[T], value: dict[str, Any], label: str, *, lists_to_tuples: bool = True) -> T:
    """``cls(**value)``, with a clear error naming unknown keys and the allowed ones;
    lists become tuples (JSON and YAML give lists for ranges) unless ``lists_to_tuples``
    is false (the class then reads lists itself)."""
    allowed = {f.name for f in dataclasses.fields(cls)}
    bad = set(value) - allowed
    if bad:
        raise BalanceEnvValueError(f"unknown {label} option(s) {sorted(bad)}; allowed: {sorted(allowed)}")
    if not lists_to_tuples:
        return cls(**value)
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in value.items()})


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real(value: Any, name: str, *, lo: float | None = None, hi: float | None = None,
         lo_open: bool = False, hi_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float within ``[lo, hi]`` (open ends if ``lo_open`` /
    ``hi_open``); a clear error otherwise."""
    lo_s = "" if lo is None else (f"> {lo:g}" if lo_open else f">= {lo:g}")
    hi_s = "" if hi is None else (f"< {hi:g}" if hi_open else f"<= {hi:g}")
    want = " and ".join(s for s in (lo_s, hi_s) if s)
    want = f"a finite number{' ' + want if want else ''}{' ' + unit if unit else ''}"
    if not _is_real(value):
        raise BalanceEnvTypeError(f"{name} must be {want}, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v) or (lo is not None and (v <= lo if lo_open else v < lo)) \
            or (hi is not None and (v >= hi if hi_open else v > hi)):
        raise BalanceEnvValueError(f"{name} must be {want}, got {value!r}")
    return v


def real_range(value: Any, name: str, *, lo: float | None = None, unit: str = "") -> tuple[float, float]:
    """A range ``(low, high)`` of two finite reals with ``lo <= low <= high``."""
    want = f"a range (low, high) of 2 finite numbers{f' with {lo:g} <= low' if lo is not None else ''} <= high" \
           f"{' ' + unit if unit else ''}"
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        raise BalanceEnvTypeError(f"{name} must be {want}, got {value!r}")
    if not all(_is_real(v) for v in value):
        raise BalanceEnvTypeError(f"{name} must be {want}, got {value!r}")
    a, b = float(value[0]), float(value[1])
    if not (math.isfinite(a) and math.isfinite(b) and a <= b and (lo is None or a >= lo)):
        raise BalanceEnvValueError(f"{name} must be {want}, got {value!r}")
    return a, b


def positive_int(value: Any, name: str) -> int:
    """``value`` as an int >= 1 (Python or NumPy integers; not bools, not floats)."""
    if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
        raise BalanceEnvTypeError(f"{name} must be a positive integer, got {value!r} ({type(value).__name__})")
    if value < 1:
        raise BalanceEnvValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def finite_vector(value: Any, name: str, size: int, unit: str = "") -> np.ndarray:
    """``value`` as a float array of shape ``(size,)``, every entry finite."""
    want = f"{size} finite numbers{' (' + unit + ')' if unit else ''}"
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise BalanceEnvTypeError(f"{name} must be {want}, got {value!r}") from exc
    if a.shape != (size,) or not np.all(np.isfinite(a)):
        raise BalanceEnvValueError(f"{name} must be {want}, got {value!r}")
    return a
