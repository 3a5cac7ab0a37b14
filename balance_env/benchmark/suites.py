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
  per controller is the largest single push survived, by bisection to 0.05 N·s.  It is
  a **picture only**: survival is not monotone in the impulse (a push that falls at
  0.63 N·s can be survived at 0.85), so a bisection can miss a falling band below the
  level it reports.  Critical levels are read from the fall-rate grids of the level
  suites instead (pushes at random times and directions, the fall rate per level).

The discriminating suites (:data:`DISCRIMINATING_SUITES`): every one draws a **world** per scenario
(:meth:`balance_env.world.WorldConfig.draw`, stored as the scenario's ``world``, a
:class:`balance_env.world.WorldSample` dict with its sensing), so every controller
meets exactly the same robot.  Model error (:func:`model_error_world`): link masses
(and their inertias) × U[0.9, 1.1], every link's COM shifted U[−3, 3] mm per axis, and
the trunk's COM shifted :data:`TRUNK_COM_SHIFT` = 25 mm horizontally in a uniform
direction (plus its U[−3, 3] mm): a 20 mm lateral trunk offset already makes open loop
fall while walking and the method's COG feedback prevents that, so the shift separates
the two.
Every one simulates the ``-v2`` ids' realistic world
(:data:`balance_env.world.REALISTIC_WORLD`): the creep-free ``elliptic_noslip`` contact,
and the COG and its velocity **estimated** from the measured joint angles and trunk
orientation through the *nominal* model (:mod:`balance_env.sensing`), as a real robot
has it; only the two ``-oracle`` twins hand the controller the simulator's true COG (as
the paper's simulation did), to show what the oracle is worth.

* ``stand-model-push``: standing 5 s on a model-error robot, one 50 ms push at
  t ∈ U[1, 2] s, direction uniform, at :data:`MODEL_PUSH_STAND_LEVELS` × ``J_cap``.
* ``walk-model-push``: the default walk on a model-error robot, one 50 ms push at
  a random time of the walking phase, direction uniform, at :data:`MODEL_PUSH_WALK_LEVELS` N·s.
* ``stand-model-error`` / ``stand-model-error-oracle``: standing 5 s, no pushes, a
  model-error robot (the two are the same worlds, sensed two ways).
* ``walk-model-error`` / ``walk-model-error-oracle``: the default walk, no pushes, a
  model-error robot (same worlds, sensed two ways).
* ``stand-soft-servo``: standing 5 s with servos kp × U[0.2, 0.5] (400–1000 N m/rad;
  kv/kp kept), one 50 ms push at t ∈ U[1, 2] s, direction uniform, at
  :data:`SOFT_STAND_LEVELS` × ``J_cap``.
* ``walk-soft-servo``: the default walk, no pushes, servos kp × U[0.2, 0.5] (kv/kp kept).
* ``stand-sustained``: the nominal robot standing 6 s, one push lasting U[0.2, 1.0] s
  from t ∈ U[1, 2] s, direction uniform, of constant force :data:`SUSTAINED_LEVELS` N
  (the level; the impulse is force × duration).
* ``stand-slope``: standing 8 s on a floor that tilts from flat from t = 0 at
  U[2, 4] °/s towards a uniform direction, up to the level :data:`SLOPE_LEVELS` (°,
  reached by 6 s at the latest), then stays; no pushes.

Scenario draws: a suite's seed (the *suite seed*) draws one scenario list, a
**draw**; ``evaluate.py --suite-seeds`` runs a suite on several draws and pools them
(``docs/draws.md``).  The draws are split once and for all: :data:`DEVELOPMENT_DRAWS`
for tuning and diagnosis (suite seed 0, what ``make evaluate`` runs, is one of them), and
:data:`REPORTING_DRAWS`, run once per claim, at the end, for the README's headline
comparisons, so that no reported number comes from a draw a controller was tuned on.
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
from ..world import REALISTIC_WORLD, WorldConfig

__all__ = [
    "SUITES", "STAND_LEVELS", "WALK_LEVELS", "ENVELOPE_DIRECTIONS", "MODEL_ERROR", "MODEL_PUSH_STAND_LEVELS",
    "MODEL_PUSH_WALK_LEVELS", "TRUNK_COM_SHIFT", "model_error_world", "SOFT_STAND_LEVELS", "SUSTAINED_LEVELS",
    "SLOPE_LEVELS", "LEVEL_UNITS", "SUITE_WORLD", "DEVELOPMENT_DRAWS", "REPORTING_DRAWS", "DRAW_SPLITS",
    "DISCRIMINATING_SUITES", "Scenario", "make_suite", "scenario_hash", "level_unit",
]

STAND_LEVELS = (0.5, 0.75, 1.0, 1.25, 1.5)
WALK_LEVELS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
MODEL_PUSH_STAND_LEVELS = (0.75, 1.0, 1.25, 1.5)
MODEL_PUSH_WALK_LEVELS = (0.5, 1.0, 1.5, 2.0)
SOFT_STAND_LEVELS = (0.25, 0.5, 0.75, 1.0)
SUSTAINED_LEVELS = (8.0, 12.0, 16.0, 20.0, 24.0)
SLOPE_LEVELS = (3.0, 6.0, 9.0, 12.0)
#: The model error of the model-error suites (a :class:`balance_env.world.WorldConfig` dict).
MODEL_ERROR = {"mass_scale": 0.1, "link_com_offset": 0.003}
#: The trunk COM shift of the model-error worlds (m, horizontal, uniform direction).
TRUNK_COM_SHIFT = 0.025
#: The world every discriminating suite builds on (the ``-v2`` ids' default).
SUITE_WORLD = dict(REALISTIC_WORLD)
_SOFT = {**SUITE_WORLD, "kp_scale": (0.2, 0.5)}
_ORACLE = None  # sensing: the simulator's true state
DISCRIMINATING_SUITES = (
    "stand-model-push", "walk-model-push", "stand-model-error", "stand-model-error-oracle", "walk-model-error",
    "walk-model-error-oracle", "stand-soft-servo", "walk-soft-servo", "stand-sustained", "stand-slope",
)
SUITES = ("stand-levels", "stand-random", "walk-levels", "walk-random", "walk-mismatch", "envelope",
          *DISCRIMINATING_SUITES)
_SUITE_IDS = {name: k for k, name in enumerate(SUITES)}
# the two sensings of one model-error suite draw the same worlds
_SUITE_IDS["stand-model-error-oracle"] = _SUITE_IDS["stand-model-error"]
_SUITE_IDS["walk-model-error-oracle"] = _SUITE_IDS["walk-model-error"]
#: The unit of a suite's push level ("" for the suites without levels).
LEVEL_UNITS = {"stand-levels": "× J_cap", "stand-random": "", "walk-levels": "N·s", "walk-random": "",
               "walk-mismatch": "", "envelope": "N·s", "stand-model-push": "× J_cap", "walk-model-push": "N·s",
               "stand-model-error": "", "stand-model-error-oracle": "", "walk-model-error": "",
               "walk-model-error-oracle": "", "stand-soft-servo": "× J_cap", "walk-soft-servo": "",
               "stand-sustained": "N", "stand-slope": "°"}


def level_unit(suite: str) -> str:
    """The unit of ``suite``'s push levels (``"× J_cap"``, ``"N·s"``, ``"N"``, ``"°"``;
    ``""`` where it has none)."""
    return LEVEL_UNITS.get(suite, "× J_cap" if suite.startswith("stand") else "N·s")
ENVELOPE_DIRECTIONS = 16

#: The development draws (suite seeds): for tuning and diagnosis, as often as one likes.  Suite seed 0
#: is what ``make evaluate`` (``evaluate.py`` without ``--seed``) runs.
DEVELOPMENT_DRAWS = (0, 1, 2, 3, 4)
#: The reporting draws: never looked at while tuning; run once per claim, at the end, for the README's
#: headline comparisons (``evaluate.py --suite-seeds reporting``).
REPORTING_DRAWS = (100, 101, 102)
#: The words ``--suite-seeds`` accepts for the two halves of the split.
DRAW_SPLITS = {"development": DEVELOPMENT_DRAWS, "reporting": REPORTING_DRAWS}


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One episode's conditions (JSON-serialisable): the pattern, the duration (s), the
    scripted pushes (dicts as :func:`balance_env.pushes.make_push` records them, impulse
    in N·s), the push level of a level suite, and the world perturbation: per-body link
    mass factors and a trunk COM offset (m) (the env's reset options of those names), or
    ``world``, a whole :class:`balance_env.world.WorldSample` dict (servos, floor, contact,
    sensing too).  ``world`` is left out of :meth:`as_dict` when ``None``, so a scenario
    without one hashes by its other fields alone (the hashes that results of the suites
    without worlds carry stay valid)."""

    suite: str
    index: int
    pattern: str
    duration: float
    pushes: tuple[dict, ...] = ()
    level: float | None = None
    mass_factors: tuple[float, ...] | None = None
    trunk_com_offset: tuple[float, float, float] | None = None
    world: dict | None = None

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["pushes"] = [dict(p) for p in self.pushes]
        if self.world is None:
            del d["world"]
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


def _push_dict(spec, pattern, start, magnitude, direction, unit, duration: float = 0.05) -> dict:
    _, rec = make_push(spec, pattern, start, magnitude, direction, unit, duration)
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


def _world(spec: RobotSpec, config: dict, rng: np.random.Generator) -> dict:
    """One world drawn from ``config`` (a WorldConfig dict) as a WorldSample dict."""
    return WorldConfig.coerce(config).draw(spec, rng).as_dict()


def model_error_world(spec: RobotSpec, rng: np.random.Generator, oracle: bool = False) -> dict:
    """One model-error world (a WorldSample dict) on :data:`SUITE_WORLD`: the trunk COM
    shifted :data:`TRUNK_COM_SHIFT` in a uniform horizontal direction (drawn first), then
    :data:`MODEL_ERROR` drawn by :meth:`balance_env.world.WorldConfig.draw`; ``oracle``
    senses the true state instead of the nominal-model estimate."""
    phi = float(rng.uniform(0.0, 2 * np.pi))
    shift = [TRUNK_COM_SHIFT * float(np.cos(phi)), TRUNK_COM_SHIFT * float(np.sin(phi)), 0.0]
    config = {**SUITE_WORLD, **MODEL_ERROR, **({"sensing": _ORACLE} if oracle else {})}
    return WorldConfig.coerce(config).draw(spec, rng, trunk_com_offset=shift).as_dict()


def _discriminating(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    out: list[Scenario] = []
    stand, walk = named_pattern(spec, "stand"), named_pattern(spec, "walk")
    walk_dur = round(walk.duration + 1.0, 3)
    lo, hi = _walk_window(walk)
    oracle = name.endswith("-oracle")
    base = name.removesuffix("-oracle")

    def add(pattern: str, duration: float, pushes: tuple = (), level: float | None = None,
            world: dict | None = None) -> None:
        out.append(Scenario(name, len(out), pattern, duration, tuple(pushes), level, world=world))

    if base in ("stand-model-push", "stand-soft-servo"):
        levels = MODEL_PUSH_STAND_LEVELS if base == "stand-model-push" else SOFT_STAND_LEVELS
        for level in levels:
            for _ in range(episodes):
                world = model_error_world(spec, rng) if base == "stand-model-push" else _world(spec, _SOFT, rng)
                t, d = float(rng.uniform(1.0, 2.0)), float(rng.uniform(0, 2 * np.pi))
                add("stand", 5.0, (_push_dict(spec, stand, t, level, d, "jcap"),), level, world)
    elif base == "walk-model-push":
        for level in MODEL_PUSH_WALK_LEVELS:
            for _ in range(episodes):
                world = model_error_world(spec, rng)
                t, d = float(rng.uniform(lo, hi)), float(rng.uniform(0, 2 * np.pi))
                add("walk", walk_dur, (_push_dict(spec, walk, t, level, d, "Ns"),), level, world)
    elif base in ("stand-model-error", "walk-model-error"):
        for _ in range(episodes):
            world = model_error_world(spec, rng, oracle)
            add("stand", 5.0, world=world) if base == "stand-model-error" else add("walk", walk_dur, world=world)
    elif base == "walk-soft-servo":
        for _ in range(episodes):
            add("walk", walk_dur, world=_world(spec, _SOFT, rng))
    elif base == "stand-sustained":
        for level in SUSTAINED_LEVELS:
            for _ in range(episodes):
                t, d = float(rng.uniform(1.0, 2.0)), float(rng.uniform(0, 2 * np.pi))
                dur = round(float(rng.uniform(0.2, 1.0)), 3)
                push = _push_dict(spec, stand, t, level * dur, d, "Ns", dur)
                add("stand", 6.0, (push,), level, _world(spec, SUITE_WORLD, rng))
    else:  # stand-slope
        for level in SLOPE_LEVELS:
            for _ in range(episodes):
                rate, d = float(rng.uniform(2.0, 4.0)), float(rng.uniform(0.0, 360.0))
                add("stand", 8.0, (), level, _world(spec, {**SUITE_WORLD, "tilt_rate_deg_s": rate,
                                                            "tilt_max_deg": level, "tilt_direction_deg": d}, rng))
    return out


def make_suite(name: str, episodes: int, seed: int = 0, spec: RobotSpec | None = None) -> list[Scenario]:
    """The scenario list of suite ``name``: ``episodes`` per level for the level
    suites, in all for the others; ``envelope`` has 2 × 16 fixed scenarios."""
    if name not in SUITES:
        raise BalanceEnvValueError(f"unknown suite {name!r}; suites are: {', '.join(SUITES)}")
    if not (isinstance(episodes, int) and not isinstance(episodes, bool) and episodes >= 1):
        raise BalanceEnvValueError(f"episodes must be a positive integer, got {episodes!r}")
    spec = spec or hoap1()
    rng = np.random.default_rng([int(seed), _SUITE_IDS[name], 20021])
    if name in DISCRIMINATING_SUITES:
        return _discriminating(name, episodes, spec, rng)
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
