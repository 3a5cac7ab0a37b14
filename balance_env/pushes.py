"""Seeded impulsive pushes, and the capture-point yardstick ``J_cap``.

A push is an impulse ``J`` (N·s), horizontal, spread over a short duration (default
50 ms) at the trunk, near COG height (method.md §6).  :class:`PushGenerator` draws
pushes from a :class:`PushConfig` with a ``numpy.random.Generator``: the time to the
next push from ``interval``, the direction uniformly on the circle, the magnitude
uniformly from ``magnitude`` — in N·s, or as a fraction of ``J_cap`` in that direction.

``J_cap`` is computed from the **pattern** at the push time (its support polygon and
COG height), not from the robot's state: the scenario, not the controller, fixes every
push, so every controller meets exactly the same impulses.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from .options import from_dict
from .pattern import Pattern, PatternSample
from .sim import Push
from .support import capture_impulse, support_polygon

__all__ = ["PushConfig", "PushRecord", "PushGenerator", "pattern_capture_impulse"]


@dataclasses.dataclass(frozen=True)
class PushConfig:
    """Random pushes.

    Attributes:
        magnitude: (low, high) of the impulse: N·s if ``unit == "Ns"``, else a
            fraction of ``J_cap`` for the push's direction (``unit == "jcap"``).
        unit: ``"Ns"`` or ``"jcap"``.
        interval: (low, high) seconds from the episode start (or the previous push's
            start) to the next push.
        duration: seconds over which each impulse is spread.
        height: push point above the trunk frame's origin (m, trunk frame).
    """

    magnitude: tuple[float, float] = (0.25, 1.0)
    unit: str = "jcap"
    interval: tuple[float, float] = (1.0, 2.0)
    duration: float = 0.05
    height: float = 0.0

    def __post_init__(self):
        if self.unit not in ("Ns", "jcap"):
            raise ValueError(f"push unit must be 'Ns' or 'jcap', got {self.unit!r}")
        for name in ("magnitude", "interval"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo <= hi):
                raise ValueError(f"push {name} must be a range 0 <= low <= high, got {getattr(self, name)!r}")
        if self.interval[1] <= 0:
            raise ValueError(f"push interval must allow a positive time, got {self.interval!r}")
        if not self.duration > 0:
            raise ValueError(f"push duration must be > 0 s, got {self.duration!r}")

    @classmethod
    def coerce(cls, value) -> PushConfig | None:
        """``None``, a :class:`PushConfig`, or a dict of its fields."""
        if value is None or isinstance(value, cls):
            return value
        if isinstance(value, dict):
            return from_dict(cls, value, "push")
        raise TypeError(f"pushes must be None, a PushConfig or a dict, got {type(value).__name__}")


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
    contact = {"double": (True, True), "right": (True, False), "left": (False, True)}[sample.support]
    poly = support_polygon(sample.feet.pos, sample.feet.rot, spec.sole_half_extents, contact)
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


class PushGenerator:
    """Draws pushes for one episode (call :meth:`schedule` up to a time horizon)."""

    def __init__(self, spec, pattern: Pattern, config: PushConfig, rng: np.random.Generator):
        self.spec, self.pattern, self.config, self.rng = spec, pattern, config, rng
        self.next_time = float(rng.uniform(*config.interval))

    def due(self, t: float) -> list[tuple[Push, PushRecord]]:
        """The pushes that start at or before ``t`` and have not been drawn yet."""
        out = []
        c = self.config
        while self.next_time <= t + 1e-12:
            direction = float(self.rng.uniform(0.0, 2.0 * np.pi))
            mag = float(self.rng.uniform(*c.magnitude))
            out.append(make_push(self.spec, self.pattern, self.next_time, mag, direction, c.unit,
                                 c.duration, c.height))
            self.next_time += float(self.rng.uniform(*c.interval))
        return out
