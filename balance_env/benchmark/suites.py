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

**Suites by name.**  Every suite is a :class:`Suite` record: its name, its fixed seed
id (the scenario generator of suite seed ``s`` is ``default_rng([s, id, 20021])``; the
id is written in the record, never taken from a position in a list, so adding a suite
re-seeds no other), its pattern, the unit of its levels, its default episodes and its
builder.  :data:`BUILTIN_SUITES` holds the built-in ones (:data:`SUITES` their names);
:func:`register_suite` adds one at run time (an id another suite has is refused, unless
it says it shares that suite's draws, as the ``-oracle`` twins do), :func:`suite_names`
lists them all and :func:`get_suite` finds one.  A suite made for a robot other than
the default (``make_suite(..., spec="strider")``) names it in each scenario
(:attr:`Scenario.robot`); the default robot's scenarios carry no name, so their hashes
are those they always had.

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
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from ..errors import BalanceEnvTypeError, BalanceEnvValueError
from ..pattern import Pattern
from ..patterns import PATTERNS, named_pattern
from ..pushes import make_push
from ..registries import Registry, RegistryError
from ..robot import DEFAULT_ROBOT, RobotSpec, get_robot, robot_name
from ..support import capture_impulse, support_polygon
from ..world import HOAP_JOINT_SPEED_LIMIT, REALISTIC_WORLD, WorldConfig

__all__ = [
    "SUITES", "STAND_LEVELS", "WALK_LEVELS", "ENVELOPE_DIRECTIONS", "MODEL_ERROR", "MODEL_PUSH_STAND_LEVELS",
    "MODEL_PUSH_WALK_LEVELS", "TRUNK_COM_SHIFT", "model_error_world", "SOFT_STAND_LEVELS", "SUSTAINED_LEVELS",
    "SLOPE_LEVELS", "LEVEL_UNITS", "SUITE_WORLD", "DEVELOPMENT_DRAWS", "REPORTING_DRAWS", "DRAW_SPLITS",
    "DISCRIMINATING_SUITES", "Scenario", "make_suite", "scenario_hash", "level_unit", "Suite", "SuiteBuilder",
    "BUILTIN_SUITES", "SuiteIdError", "STEP_WORLD", "STEP_STAND_LEVELS", "STEP_DIRECTIONS", "STATUE_LEVELS",
    "STATUE_FACTOR", "statue_level", "STEPPING_SUITES", "STEP_SUITE_CONTROLLERS",
    "register_suite", "unregister_suite", "suite_names", "get_suite",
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
    without worlds carry stay valid).  ``robot`` is the registered name of the robot it
    was drawn for (:func:`balance_env.robot.robot_name`), ``None`` for the default robot
    (:data:`balance_env.robot.DEFAULT_ROBOT`), and left out of :meth:`as_dict` then, for
    the same reason; :func:`~balance_env.benchmark.runner.run_episode` runs a scenario
    on its robot."""

    suite: str
    index: int
    pattern: str
    duration: float
    pushes: tuple[dict, ...] = ()
    level: float | None = None
    mass_factors: tuple[float, ...] | None = None
    trunk_com_offset: tuple[float, float, float] | None = None
    world: dict | None = None
    robot: str | None = None

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["pushes"] = [dict(p) for p in self.pushes]
        for key in ("world", "robot"):
            if d[key] is None:
                del d[key]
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


def model_error_world(spec: RobotSpec, rng: np.random.Generator, oracle: bool = False,
                      base: Mapping | None = None) -> dict:
    """One model-error world (a WorldSample dict) on :data:`SUITE_WORLD`: the trunk COM
    shifted :data:`TRUNK_COM_SHIFT` in a uniform horizontal direction (drawn first), then
    :data:`MODEL_ERROR` drawn by :meth:`balance_env.world.WorldConfig.draw`; ``oracle``
    senses the true state instead of the nominal-model estimate."""
    phi = float(rng.uniform(0.0, 2 * np.pi))
    shift = [TRUNK_COM_SHIFT * float(np.cos(phi)), TRUNK_COM_SHIFT * float(np.sin(phi)), 0.0]
    config = {**(SUITE_WORLD if base is None else base), **MODEL_ERROR, **({"sensing": _ORACLE} if oracle else {})}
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


def _stand_levels(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    out: list[Scenario] = []
    pat = named_pattern(spec, "stand")
    for level in STAND_LEVELS:
        for _ in range(episodes):
            t, d = float(rng.uniform(1.0, 2.0)), float(rng.uniform(0, 2 * np.pi))
            out.append(Scenario(name, len(out), "stand", 5.0, (_push_dict(spec, pat, t, level, d, "jcap"),), level))
    return out


def _stand_random(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    out: list[Scenario] = []
    pat = named_pattern(spec, "stand")
    for _ in range(episodes):
        out.append(Scenario(name, len(out), "stand", 10.0, _random_pushes(spec, pat, rng, 10.0, 0.25, 1.0)))
    return out


def _walk(spec: RobotSpec) -> tuple[Pattern, float, float, float]:
    """The walk, its episode duration (the walk + 1 s) and the window of its single supports."""
    pat = named_pattern(spec, "walk")
    lo, hi = _walk_window(pat)
    return pat, round(pat.duration + 1.0, 3), lo, hi


def _walk_levels(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    out: list[Scenario] = []
    pat, dur, lo, hi = _walk(spec)
    for level in WALK_LEVELS:
        for _ in range(episodes):
            t, d = float(rng.uniform(lo, hi)), float(rng.uniform(0, 2 * np.pi))
            push = _push_dict(spec, pat, t, level, d, "Ns")
            out.append(Scenario(name, len(out), "walk", dur, (push,), level))
    return out


def _walk_random(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    out: list[Scenario] = []
    pat, dur, _, _ = _walk(spec)
    for _ in range(episodes):
        out.append(Scenario(name, len(out), "walk", dur, _random_pushes(spec, pat, rng, dur, 0.1, 0.4)))
    return out


def _walk_mismatch(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    out: list[Scenario] = []
    _, dur, _, _ = _walk(spec)
    nb = spec.template.nbody
    for _ in range(episodes):
        f = np.ones(nb)
        f[1:] = rng.uniform(0.9, 1.1, nb - 1)
        off = rng.uniform(-0.01, 0.01, 3)
        out.append(Scenario(name, len(out), "walk", dur, (), None,
                            tuple(float(x) for x in f), tuple(float(x) for x in off)))
    return out


def _envelope(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    out: list[Scenario] = []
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


#: The stepping suites' world (issue 21): the discriminating suites' realistic world with the
#: servos' speed limit on (5 rad/s), where a capture step's fast swing is what it binds.
STEP_WORLD = {**SUITE_WORLD, "joint_speed_limit": HOAP_JOINT_SPEED_LIMIT}
#: ``stand-step-push``'s levels: multiples of the statue's critical push in the push's direction.
STEP_STAND_LEVELS = (1.0, 1.25, 1.5, 1.75, 2.0)
#: The push directions of the stepping suites (8, every 45°, 0 = forward).
STEP_DIRECTIONS = 8
#: The locked-joint statue's critical standing push per direction (N·s, HOAP-1), frozen: the
#: standing envelope's ``open_loop`` row of docs/results.md (bisection to 0.05 N·s), the same
#: numbers as :data:`balance_env.capturability.HOAP1_STATUE_LEVELS`.
STATUE_LEVELS = {0: 2.45, 1: 3.49, 2: 3.76, 3: 3.84, 4: 2.45, 5: 3.84, 6: 3.76, 7: 3.49}
#: Another robot's statue level: its capture impulse ``J_cap`` per direction times this (HOAP-1's
#: statue over ``J_cap``, 1.26–1.39 by direction; the fore–aft value).
STATUE_FACTOR = 1.26


def statue_level(spec: RobotSpec, k: int) -> float:
    """The statue's critical standing push (N·s) in direction ``k`` of :data:`STEP_DIRECTIONS`:
    HOAP-1's measured level, for another robot ``STATUE_FACTOR × J_cap``."""
    if robot_name(spec) == "hoap1":
        return STATUE_LEVELS[k]
    p = named_pattern(spec, "stand").sample(0)
    poly = support_polygon(p.feet.pos, p.feet.rot, spec.sole_half_extents, p.contact)
    a = 2 * np.pi * k / STEP_DIRECTIONS
    j = capture_impulse(poly, np.asarray(p.com), np.array([np.cos(a), np.sin(a)]), spec.total_mass,
                        float(p.com[2] - p.zmp[2]))
    return round(STATUE_FACTOR * float(j), 3)


def _step_world(spec: RobotSpec, rng: np.random.Generator, model_error: bool) -> dict:
    return model_error_world(spec, rng, base=STEP_WORLD) if model_error else _world(spec, STEP_WORLD, rng)


def _stand_step(name: str, episodes: int, spec: RobotSpec, rng: np.random.Generator) -> list[Scenario]:
    """``stand-step-push``: per level, ``episodes`` scenarios going round the 8 directions
    (scenario k of a level pushes towards direction k mod 8), the first 8 of each round of 16
    on the nominal robot, the next 8 on the model-error family; one trunk push of 50–100 ms
    at U[1, 2] s of ``level × statue_level``; 5 s.  ``stand-step-repeated``: 2–4 pushes
    0.5–1.5 s apart, each U[1.0, 1.5] × the statue's level towards a uniform one of the 8
    directions, the first at U[1, 2] s; the run ends 2.5 s after the last; nominal and
    model-error robots alternate."""
    out: list[Scenario] = []
    stand = named_pattern(spec, "stand")
    levels = [statue_level(spec, k) for k in range(STEP_DIRECTIONS)]
    if name == "stand-step-push":
        for level in STEP_STAND_LEVELS:
            for k in range(episodes):
                d = k % STEP_DIRECTIONS
                world = _step_world(spec, rng, model_error=(k // STEP_DIRECTIONS) % 2 == 1)
                t, dur = float(rng.uniform(1.0, 2.0)), round(float(rng.uniform(0.05, 0.1)), 3)
                push = _push_dict(spec, stand, t, level * levels[d], 2 * np.pi * d / STEP_DIRECTIONS, "Ns", dur)
                out.append(Scenario(name, len(out), "stand", 5.0, (push,), level, world=world))
        return out
    for k in range(episodes):  # stand-step-repeated
        world = _step_world(spec, rng, model_error=k % 2 == 1)
        n = int(rng.integers(2, 5))
        t, pushes = float(rng.uniform(1.0, 2.0)), []
        for _ in range(n):
            d = int(rng.integers(STEP_DIRECTIONS))
            factor, dur = float(rng.uniform(1.0, 1.5)), round(float(rng.uniform(0.05, 0.1)), 3)
            pushes.append(_push_dict(spec, stand, t, factor * levels[d], 2 * np.pi * d / STEP_DIRECTIONS, "Ns", dur))
            t += dur + float(rng.uniform(0.5, 1.5))
        end = pushes[-1]["start"] + pushes[-1]["duration"] + 2.5
        out.append(Scenario(name, len(out), "stand", round(end, 3), tuple(pushes), None, world=world))
    return out


#: ``builder(name, episodes, spec, rng) -> [Scenario]``: a suite's scenario list, ``episodes``
#: per level (or in all), for robot ``spec``, drawn from ``rng`` alone; scenario ``k`` has
#: ``suite=name`` and ``index=k``.
SuiteBuilder = Callable[[str, int, RobotSpec, np.random.Generator], list[Scenario]]


@dataclasses.dataclass(frozen=True)
class Suite:
    """One benchmark suite.

    Attributes:
        name: its name (``--suite``).
        id: its seed id: suite seed ``s`` draws from ``default_rng([s, id, 20021])``.
            Fixed, and another suite's only where the two share their draws on purpose
            (``shares_draws_with``).
        pattern: the pattern its scenarios run (``"stand"`` / ``"walk"``; ``None``: both).
        builder: the scenario list (:data:`SuiteBuilder`).
        level_unit: the unit of its levels (``"× J_cap"``, ``"N·s"``, ``"N"``, ``"°"``;
            ``""``: it has none).
        default_episodes: the episodes ``balance-evaluate`` runs without ``--episodes``
            (per level in a level suite, in all otherwise).
        discriminating: one of :data:`DISCRIMINATING_SUITES` (a model-error, servo,
            sustained-push or slope world, realistic sensing: the standard comparison).
        shares_draws_with: the suite whose id (and so whose draws) this one takes on
            purpose (the ``-oracle`` twins: the same worlds, sensed another way).
    """

    name: str
    id: int
    pattern: str | None
    builder: SuiteBuilder
    level_unit: str = ""
    default_episodes: int = 4
    discriminating: bool = False
    shares_draws_with: str | None = None


#: The built-in suites, in :data:`SUITES` order.  Their ids are frozen: they are the
#: positions the suites once had in ``SUITES`` (the ``-oracle`` twins share their base's),
#: and every draw depends on them.
BUILTIN_SUITES: dict[str, Suite] = {s.name: s for s in (
    Suite("stand-levels", 0, "stand", _stand_levels, "× J_cap"),
    Suite("stand-random", 1, "stand", _stand_random),
    Suite("walk-levels", 2, "walk", _walk_levels, "N·s"),
    Suite("walk-random", 3, "walk", _walk_random),
    Suite("walk-mismatch", 4, "walk", _walk_mismatch),
    Suite("envelope", 5, None, _envelope, "N·s"),
    # the discriminating suites: 10 per level, 40 in all without levels (a fall-rate difference of 0.2
    # whose discordant scenarios go one way is significant, McNemar p < 0.05, with probability 0.84)
    Suite("stand-model-push", 6, "stand", _discriminating, "× J_cap", 10, True),
    Suite("walk-model-push", 7, "walk", _discriminating, "N·s", 10, True),
    Suite("stand-model-error", 8, "stand", _discriminating, "", 40, True),
    Suite("stand-model-error-oracle", 8, "stand", _discriminating, "", 40, True, "stand-model-error"),
    Suite("walk-model-error", 10, "walk", _discriminating, "", 40, True),
    Suite("walk-model-error-oracle", 10, "walk", _discriminating, "", 40, True, "walk-model-error"),
    Suite("stand-soft-servo", 12, "stand", _discriminating, "× J_cap", 10, True),
    Suite("walk-soft-servo", 13, "walk", _discriminating, "", 40, True),
    Suite("stand-sustained", 14, "stand", _discriminating, "N", 8, True),
    Suite("stand-slope", 15, "stand", _discriminating, "°", 10, True),
    # the stepping suites (issue 21): the speed-limited realistic world, beyond the statue (id 17 is kept
    # for walk-step-push)
    Suite("stand-step-push", 16, "stand", _stand_step, "× statue", 16),
    Suite("stand-step-repeated", 18, "stand", _stand_step, "", 40),
)}
#: The stepping suites (not in the standard comparison: their controllers are :data:`STEP_SUITE_CONTROLLERS`).
STEPPING_SUITES = ("stand-step-push", "stand-step-repeated")
#: What the stepping suites run by default: open loop, the pure method, the stepper's base and the stepper.
STEP_SUITE_CONTROLLERS = ("open_loop", "cog_jacobian", "cog_jacobian_damped", "cog_jacobian_damped_step")
#: The built-in suites' names (:func:`suite_names`: with the registered ones).
SUITES = tuple(BUILTIN_SUITES)
#: The suites of the standard comparison.
DISCRIMINATING_SUITES = tuple(n for n, su in BUILTIN_SUITES.items() if su.discriminating)
#: The unit of a built-in suite's push level ("" for the suites without levels).
LEVEL_UNITS = {n: su.level_unit for n, su in BUILTIN_SUITES.items()}


class SuiteIdError(RegistryError):
    """A suite whose seed id another suite has (it would draw that suite's scenarios)."""


def _check_suite(name: str, suite: Suite) -> None:
    if not isinstance(suite, Suite):
        raise BalanceEnvTypeError(f"register a balance_env.benchmark.suites.Suite, got {type(suite).__name__}")
    if not (isinstance(suite.id, int) and not isinstance(suite.id, bool) and suite.id >= 0):
        raise BalanceEnvValueError(f"suite {name!r}: its id must be a non-negative integer, got {suite.id!r}")
    if suite.pattern is not None and suite.pattern not in PATTERNS:
        raise BalanceEnvValueError(f"suite {name!r}: pattern {suite.pattern!r}; allowed: {', '.join(PATTERNS)} or "
                                   "None (several)")
    if not callable(suite.builder):
        raise BalanceEnvTypeError(f"suite {name!r}: its builder must be callable (name, episodes, spec, rng) -> "
                                  f"[Scenario], got {type(suite.builder).__name__}")
    if not isinstance(suite.level_unit, str):
        raise BalanceEnvTypeError(f"suite {name!r}: level_unit must be a string, got {suite.level_unit!r}")
    n = suite.default_episodes
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise BalanceEnvValueError(f"suite {name!r}: default_episodes must be a positive integer, got {n!r}")
    twin = suite.shares_draws_with
    if twin is not None and (twin not in _REGISTRY or _REGISTRY.get(twin).id != suite.id):
        known = f" (its id is {_REGISTRY.get(twin).id})" if twin in _REGISTRY else ""
        raise SuiteIdError(f"suite {name!r} shares the draws of {twin!r}, which is not a suite of id "
                           f"{suite.id}{known}")
    clash = [n for n, other in _REGISTRY.items() if other.id == suite.id
             and (twin is None or (n != twin and other.shares_draws_with != twin))]
    if clash:
        used = sorted({other.id for _, other in _REGISTRY.items()})
        raise SuiteIdError(f"suite {name!r}: id {suite.id} is the seed id of {', '.join(clash)}, so it would draw "
                           f"the same random numbers; choose an id no suite has (taken: "
                           f"{', '.join(map(str, used))}; e.g. {max(used) + 1}), or set shares_draws_with to "
                           "draw the same ones on purpose")


_REGISTRY: Registry[Suite] = Registry("suite", BUILTIN_SUITES, check=_check_suite)


def register_suite(suite: Suite) -> Suite:
    """Make ``suite`` available by its name in this process (:func:`make_suite`,
    ``balance-evaluate --suite``); returns it.  A name taken is a
    :class:`~balance_env.registries.DuplicateNameError`, an id another suite has a
    :class:`SuiteIdError`."""
    if not isinstance(suite, Suite):
        raise BalanceEnvTypeError(f"register a balance_env.benchmark.suites.Suite, got {type(suite).__name__}")
    return _REGISTRY.register(suite.name, suite)


def unregister_suite(name: str) -> None:
    """Undo :func:`register_suite` (a built-in suite cannot be removed)."""
    _REGISTRY.unregister(name)


def suite_names() -> tuple[str, ...]:
    """Every suite's name: :data:`SUITES`, then those registered."""
    return _REGISTRY.names()


def get_suite(name: str) -> Suite:
    """The :class:`Suite` of ``name``; an unknown name is an error listing the known ones."""
    return _REGISTRY.get(name)


def level_unit(suite: str) -> str:
    """The unit of ``suite``'s push levels (``"× J_cap"``, ``"N·s"``, ``"N"``, ``"°"``;
    ``""`` where it has none)."""
    if suite in _REGISTRY:
        return _REGISTRY.get(suite).level_unit
    return "× J_cap" if suite.startswith("stand") else "N·s"


def make_suite(name: str, episodes: int, seed: int = 0, spec: RobotSpec | str | None = None) -> list[Scenario]:
    """The scenario list of suite ``name``: ``episodes`` per level for the level
    suites, in all for the others; ``envelope`` has 2 × 16 fixed scenarios.  ``spec``:
    the robot (a :class:`RobotSpec` or a name; default :data:`balance_env.robot.DEFAULT_ROBOT`),
    named in every scenario when it is not the default."""
    suite = get_suite(name)
    if not (isinstance(episodes, int) and not isinstance(episodes, bool) and episodes >= 1):
        raise BalanceEnvValueError(f"episodes must be a positive integer, got {episodes!r}")
    spec = get_robot(spec)
    rng = np.random.default_rng([int(seed), suite.id, 20021])
    out = list(suite.builder(name, episodes, spec, rng))
    for k, sc in enumerate(out):
        if not isinstance(sc, Scenario) or sc.suite != name or sc.index != k:
            raise BalanceEnvValueError(f"suite {name!r}: its builder must return Scenarios of suite {name!r} with "
                                       f"indices 0, 1, ...; item {k} is {sc!r}")
    robot = robot_name(spec)
    if robot != DEFAULT_ROBOT:
        out = [dataclasses.replace(sc, robot=robot) for sc in out]
    return out


def scenario_hash(scenarios: Iterable[Scenario]) -> str:
    """SHA-256 of the canonical JSON of a scenario list."""
    text = json.dumps([s.as_dict() for s in scenarios], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
