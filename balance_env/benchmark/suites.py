"""Benchmark suites: deterministic scenario lists made from a seed.

A **suite** is a list of :class:`Scenario` generated from a seed (:func:`make_suite`).
The list, not the controller, fixes every push (in N·s, with its ``J/J_cap`` ratio
computed from the pattern) and every world perturbation; its SHA-256
(:func:`scenario_hash`) travels with every result so that results of different lists
are never compared.

Suites (``SUITES``):

* ``stand-levels``: standing 5 s, one push at t ∈ U[1, 2] s, direction uniform, at the
  levels 0.5, 0.75, 1.0, 1.25, 1.5 × ``J_cap(direction)``; ``episodes`` per level.
* ``stand-random``: the paper's Fig. 5 setting: standing 10 s, a push every U[1, 2] s,
  random direction, U[0.25, 1.0] · ``J_cap``.
* ``walk-levels``: the default walk, one push at a random time of the walking phase,
  random direction, at :data:`WALK_LEVELS` N·s.
* ``walk-random``: walking with a push every U[1, 2] s, U[0.1, 0.4] · ``J_cap``.
* ``walk-mismatch``: walking, no pushes, link masses × U[0.9, 1.1], trunk COM offset
  U[−10, 10] mm per axis, against the nominal controller.
* ``envelope``: 16 directions × {standing, mid single support of the walk}; the result
  per controller is the largest single push survived, by bisection to 0.05 N·s.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Iterable, Mapping

import numpy as np

from ..errors import BalanceEnvTypeError, BalanceEnvValueError
from ..pattern import Pattern
from ..patterns import named_pattern
from ..pushes import make_push
from ..robot import RobotSpec, hoap1

__all__ = [
    "SUITES", "STAND_LEVELS", "WALK_LEVELS", "ENVELOPE_DIRECTIONS", "Scenario", "make_suite", "scenario_hash",
]

STAND_LEVELS = (0.5, 0.75, 1.0, 1.25, 1.5)
WALK_LEVELS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
SUITES = ("stand-levels", "stand-random", "walk-levels", "walk-random", "walk-mismatch", "envelope")
_SUITE_IDS = {name: k for k, name in enumerate(SUITES)}
ENVELOPE_DIRECTIONS = 16


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One episode's conditions (JSON-serialisable): the pattern, the duration (s), the
    scripted pushes (dicts as :func:`balance_env.pushes.make_push` records them, impulse
    in N·s), the push level of a level suite, and the world perturbation (link mass
    factors, trunk COM offset in m) if any."""

    suite: str
    index: int
    pattern: str
    duration: float
    pushes: tuple[dict, ...] = ()
    level: float | None = None
    mass_factors: tuple[float, ...] | None = None
    trunk_com_offset: tuple[float, float, float] | None = None

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["pushes"] = [dict(p) for p in self.pushes]
        return d

    @classmethod
    def from_dict(cls, d: Mapping) -> Scenario:
        """The inverse of :meth:`as_dict` (lists back to tuples)."""
        if not isinstance(d, Mapping):
            raise BalanceEnvTypeError(f"a scenario must be a dict, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        if set(d) - names:
            raise BalanceEnvValueError(f"unknown scenario keys {sorted(set(d) - names)}; allowed: {sorted(names)}")
        mf, off = d.get("mass_factors"), d.get("trunk_com_offset")
        return cls(**{**d, "pushes": tuple(d.get("pushes", ())),
                      "mass_factors": tuple(mf) if mf else None,
                      "trunk_com_offset": tuple(off) if off else None})


def _push_dict(spec, pattern, start, magnitude, direction, unit) -> dict:
    _, rec = make_push(spec, pattern, start, magnitude, direction, unit)
    return {"start": round(rec.start, 3), "impulse": list(rec.impulse), "duration": rec.duration,
            "magnitude": rec.magnitude, "direction": rec.direction, "j_cap": rec.j_cap, "ratio": rec.ratio}


def _walk_window(pattern: Pattern) -> tuple[float, float]:
    """The time span of the walk in which a foot is swinging (first to last single support)."""
    single = np.flatnonzero(pattern.support != 0)
    if single.size == 0:
        return 1.0, max(pattern.duration - 1.0, 1.0)
    return single[0] * pattern.dt, single[-1] * pattern.dt


def _mid_single_support(pattern: Pattern) -> float:
    """The middle of the single-support phase nearest the middle of the walk."""
    sup = pattern.support
    starts = np.flatnonzero((sup[1:] != 0) & (sup[:-1] == 0)) + 1
    ends = np.flatnonzero((sup[1:] == 0) & (sup[:-1] != 0)) + 1
    if starts.size == 0 or ends.size == 0:
        return pattern.duration / 2
    mids = [(s + e) / 2 for s in starts for e in ends[ends > s][:1]]
    k = int(np.argmin(np.abs(np.array(mids) - len(pattern) / 2)))
    return round(mids[k] * pattern.dt, 3)


def _random_pushes(spec, pat, rng, until: float, lo: float, hi: float) -> tuple[dict, ...]:
    """A push every U[1, 2] s from U[1, 2] s until ``until`` − 50 ms, U[lo, hi] · J_cap."""
    pushes, t = [], float(rng.uniform(1.0, 2.0))
    while t < until - 0.05:
        pushes.append(_push_dict(spec, pat, t, float(rng.uniform(lo, hi)), float(rng.uniform(0, 2 * np.pi)), "jcap"))
        t += float(rng.uniform(1.0, 2.0))
    return tuple(pushes)


def make_suite(name: str, episodes: int, seed: int = 0, spec: RobotSpec | None = None) -> list[Scenario]:
    """The scenario list of suite ``name``: ``episodes`` per level for the level
    suites, in all for the others; ``envelope`` has 2 × 16 fixed scenarios."""
    if name not in SUITES:
        raise BalanceEnvValueError(f"unknown suite {name!r}; suites are: {', '.join(SUITES)}")
    if not (isinstance(episodes, int) and not isinstance(episodes, bool) and episodes >= 1):
        raise BalanceEnvValueError(f"episodes must be a positive integer, got {episodes!r}")
    spec = spec or hoap1()
    rng = np.random.default_rng([int(seed), _SUITE_IDS[name], 20021])
    out: list[Scenario] = []
    if name == "stand-levels":
        pat = named_pattern(spec, "stand")
        for level in STAND_LEVELS:
            for _ in range(episodes):
                t, d = float(rng.uniform(1.0, 2.0)), float(rng.uniform(0, 2 * np.pi))
                out.append(Scenario(name, len(out), "stand", 5.0, (_push_dict(spec, pat, t, level, d, "jcap"),), level))
    elif name == "stand-random":
        pat = named_pattern(spec, "stand")
        for _ in range(episodes):
            out.append(Scenario(name, len(out), "stand", 10.0, _random_pushes(spec, pat, rng, 10.0, 0.25, 1.0)))
    elif name in ("walk-levels", "walk-random", "walk-mismatch"):
        pat = named_pattern(spec, "walk")
        dur = round(pat.duration + 1.0, 3)
        lo, hi = _walk_window(pat)
        if name == "walk-levels":
            for level in WALK_LEVELS:
                for _ in range(episodes):
                    t, d = float(rng.uniform(lo, hi)), float(rng.uniform(0, 2 * np.pi))
                    push = _push_dict(spec, pat, t, level, d, "Ns")
                    out.append(Scenario(name, len(out), "walk", dur, (push,), level))
        elif name == "walk-random":
            for _ in range(episodes):
                out.append(Scenario(name, len(out), "walk", dur, _random_pushes(spec, pat, rng, dur, 0.1, 0.4)))
        else:
            nb = spec.template.nbody
            for _ in range(episodes):
                f = np.ones(nb)
                f[1:] = rng.uniform(0.9, 1.1, nb - 1)
                off = rng.uniform(-0.01, 0.01, 3)
                out.append(Scenario(name, len(out), "walk", dur, (), None,
                                    tuple(float(x) for x in f), tuple(float(x) for x in off)))
    else:  # envelope
        for pattern_name in ("stand", "walk"):
            pat = named_pattern(spec, pattern_name)
            if pattern_name == "stand":
                t, dur = 1.5, 4.0
            else:
                t, dur = _mid_single_support(pat), round(pat.duration + 1.0, 3)
            for k in range(ENVELOPE_DIRECTIONS):
                d = 2 * np.pi * k / ENVELOPE_DIRECTIONS
                out.append(Scenario(name, len(out), pattern_name, dur, (_push_dict(spec, pat, t, 1.0, d, "Ns"),), None))
    return out


def scenario_hash(scenarios: Iterable[Scenario]) -> str:
    """SHA-256 of the canonical JSON of a scenario list."""
    text = json.dumps([s.as_dict() for s in scenarios], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
