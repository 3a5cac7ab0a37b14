"""Seeded impulsive pushes, and the capture-point yardstick ``J_cap``.

A push is an impulse ``J`` (N·s), horizontal, spread over a short duration (default
50 ms) at the trunk, near COG height (method.md §6).  :class:`PushGenerator` draws
pushes from a :class:`PushConfig` with a ``numpy.random.Generator``: the time to the
next push from ``interval``, the direction uniformly on the circle, the magnitude
uniformly from ``magnitude`` — in N·s, or as a fraction of ``J_cap`` in that direction.

``J_cap`` is computed from the **pattern** at the push time (its support polygon and
COG height), not from the robot's state: the scenario, not the controller, fixes every
push, so every controller meets exactly the same impulses.

Limits (checked when a config is built): ``magnitude`` and ``interval`` are ranges of
two finite numbers ``0 <= low <= high``; ``duration`` is finite and > 0; ``interval``'s
low end is at least the push ``duration`` (pushes never overlap, and one control step
can never schedule more than a few pushes); ``height`` is finite.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numpy as np

from .errors import BalanceEnvTypeError, BalanceEnvValueError
from .options import finite_vector, from_dict, real, real_range
from .pattern import Pattern, PatternSample
from .sim import Push
from .support import capture_impulse, support_polygon

__all__ = ["PushConfig", "PushRecord", "PushGenerator", "pattern_capture_impulse", "make_push", "scripted_push"]


@dataclasses.dataclass(frozen=True)
class PushConfig:
    """Random pushes.

    Attributes:
        magnitude: (low, high) of the impulse: N·s if ``unit == "Ns"``, else a
            fraction of ``J_cap`` for the push's direction (``unit == "jcap"``).
        unit: ``"Ns"`` or ``"jcap"``.
        interval: (low, high) seconds from the episode start (or the previous push's
            start) to the next push; ``low >= duration``.
        duration: seconds over which each impulse is spread (finite, > 0).
        height: push point above the trunk frame's origin (m, trunk frame).
        max_pushes: at most this many pushes per episode (``None``: no limit).  One
            push per episode at U[1, 2] s is how the benchmark's level suites push
            (``{"interval": (1, 2), "max_pushes": 1}``), so every episode's outcome is
            that push's.
    """

    magnitude: tuple[float, float] = (0.25, 1.0)
    unit: str = "jcap"
    interval: tuple[float, float] = (1.0, 2.0)
    duration: float = 0.05
    height: float = 0.0
    max_pushes: int | None = None

    def __post_init__(self):
        if not isinstance(self.unit, str) or self.unit not in ("Ns", "jcap"):
            raise BalanceEnvValueError(f"push unit must be 'Ns' or 'jcap', got {self.unit!r}")
        unit = "N·s" if self.unit == "Ns" else "× J_cap"
        object.__setattr__(self, "magnitude", real_range(self.magnitude, "push magnitude", lo=0.0, unit=unit))
        duration = real(self.duration, "push duration", lo=0.0, lo_open=True, unit="s")
        object.__setattr__(self, "duration", duration)
        interval = real_range(self.interval, "push interval", lo=0.0, unit="s")
        if interval[0] < duration:
            raise BalanceEnvValueError(f"push interval must be a range (low, high) with low >= the push duration "
                                       f"({duration:g} s), so that pushes never overlap; got {self.interval!r}")
        object.__setattr__(self, "interval", interval)
        object.__setattr__(self, "height", real(self.height, "push height", unit="m"))
        m = self.max_pushes
        if m is not None and (isinstance(m, bool) or not isinstance(m, (int, np.integer)) or m < 1):
            raise BalanceEnvValueError(f"push max_pushes must be None or a positive integer, got {m!r}")

    @classmethod
    def coerce(cls, value) -> PushConfig | None:
        """``None``, a :class:`PushConfig`, or a dict of its fields."""
        if value is None or isinstance(value, cls):
            return value
        if isinstance(value, dict):
            return from_dict(cls, value, "push")
        raise BalanceEnvTypeError(f"pushes must be None, a PushConfig or a dict, got {type(value).__name__}")


class PushRecord(NamedTuple):
    """A push as it was applied."""

    start: float
    impulse: tuple[float, float, float]
    magnitude: float
    direction: float
    """Radians, from +x towards +y."""
    duration: float
    j_cap: float
    ratio: float
    """``magnitude / j_cap``."""

    def as_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else float(v)) for k, v in self._asdict().items()}


def pattern_capture_impulse(spec, sample: PatternSample, direction: float) -> float:
    """``J_cap`` for a push along ``direction`` at a pattern sample (method.md §6)."""
    poly = support_polygon(sample.feet.pos, sample.feet.rot, spec.sole_half_extents, sample.contact)
    u = np.array([np.cos(direction), np.sin(direction)])
    ground = float(np.mean(sample.feet.pos[:, 2]))
    return capture_impulse(poly, sample.com, u, spec.total_mass, ground_z=ground)


def make_push(spec, pattern: Pattern, start: float, magnitude: float, direction: float,
              unit: str = "Ns", duration: float = 0.05, height: float = 0.0) -> tuple[Push, PushRecord]:
    """One exact push: ``magnitude`` in N·s or in ``J_cap`` units along ``direction``."""
    sample = pattern.sample(int(round(start / pattern.dt)))
    j_cap = pattern_capture_impulse(spec, sample, direction)
    j = magnitude * j_cap if unit == "jcap" else magnitude
    imp = (float(j * np.cos(direction)), float(j * np.sin(direction)), 0.0)
    rec = PushRecord(float(start), imp, float(j), float(direction), float(duration), float(j_cap),
                     float(j / j_cap) if j_cap > 0 else float("inf"))
    return Push(float(start), imp, float(duration), (0.0, 0.0, float(height))), rec


#: The keys a scripted push dict may carry (those of :class:`PushRecord`; only ``start``,
#: ``impulse`` and ``duration`` are read, the others are the benchmark's bookkeeping).
SCRIPTED_PUSH_KEYS = tuple(PushRecord._fields)


def scripted_push(spec, pattern: Pattern, p: dict[str, Any]) -> tuple[Push, PushRecord]:
    """One exact push from a dict: ``start`` (s, >= 0), ``impulse`` (3 numbers, N·s, world
    frame) and optionally ``duration`` (s, default 0.05), applied at the trunk origin."""
    if not isinstance(p, dict):
        raise BalanceEnvTypeError(f"a scripted push must be a dict with 'start' and 'impulse', got {p!r}")
    bad = set(p) - set(SCRIPTED_PUSH_KEYS)
    missing = {"start", "impulse"} - set(p)
    if bad or missing:
        raise BalanceEnvValueError(f"scripted push {p!r}: unknown key(s) {sorted(bad)}, missing {sorted(missing)}; "
                                   f"it needs 'start' and 'impulse', may have {list(SCRIPTED_PUSH_KEYS)}")
    start = real(p["start"], "push start", lo=0.0, unit="s")
    imp = finite_vector(p["impulse"], "push impulse", 3, "N·s")
    duration = real(p.get("duration", 0.05), "push duration", lo=0.0, lo_open=True, unit="s")
    mag = float(np.linalg.norm(imp[:2]))
    _, rec = make_push(spec, pattern, start, mag, float(np.arctan2(imp[1], imp[0])), "Ns", duration)
    rec = rec._replace(impulse=tuple(float(v) for v in imp))
    return Push(start, tuple(imp), duration), rec


class PushGenerator:
    """Draws pushes for one episode (:meth:`due` gives those due by a time)."""

    def __init__(self, spec, pattern: Pattern, config: PushConfig, rng: np.random.Generator):
        self.spec, self.pattern, self.config, self.rng = spec, pattern, config, rng
        self.next_time = float(rng.uniform(*config.interval))
        self.drawn = 0

    def due(self, t: float) -> list[tuple[Push, PushRecord]]:
        """The pushes that start at or before ``t`` and have not been drawn yet."""
        out = []
        c = self.config
        while self.next_time <= t + 1e-12 and (c.max_pushes is None or self.drawn < c.max_pushes):
            self.drawn += 1
            direction = float(self.rng.uniform(0.0, 2.0 * np.pi))
            mag = float(self.rng.uniform(*c.magnitude))
            out.append(make_push(self.spec, self.pattern, self.next_time, mag, direction, c.unit,
                                 c.duration, c.height))
            self.next_time += float(self.rng.uniform(*c.interval))
        return out
