"""Seeded push-recovery benchmarks: scenario suites, the episode runner, statistics.

A **suite** is a deterministic list of scenarios generated from a seed
(:func:`make_suite`).  The list, not the controller, fixes every push (in N·s, with its
``J/J_cap`` ratio computed from the pattern) and every world perturbation; its SHA-256
(:func:`scenario_hash`) travels with every result so results of different lists are
never compared.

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

Controllers (:func:`controller_names`): the analytic ones by name (``open_loop``,
``cog_jacobian``, ``legs_only``, ``ankles_only``, ``cog_jacobian_clamped``,
``cog_jacobian_world``, ``cog_jacobian_guarded``), ``joint_residual`` (the environment
in its pure-RL mode with a zero action: open loop again, through the other code path,
as a check), and saved agents ``ppo:PATH`` / ``sac:PATH``.

Every episode is checked for a fall every 10 ms (the rule of :func:`balance_env.sim.fallen`),
and its metrics are sampled at the same instants, whichever path runs it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Iterable
from typing import Any

import numpy as np

from .controllers import CONTROLLERS, make_controller
from .pattern import Pattern
from .pushes import make_push
from .robot import RobotSpec, hoap1
from .sim import Push, Simulation, SimulationUnstable, fallen
from .support import support_margin

__all__ = [
    "SUITES", "STAND_LEVELS", "WALK_LEVELS", "Scenario", "make_suite", "scenario_hash", "run_episode",
    "wilson_interval", "critical_level", "summarize", "controller_names", "envelope_search",
]

STAND_LEVELS = (0.5, 0.75, 1.0, 1.25, 1.5)
WALK_LEVELS = (0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5)
SUITES = ("stand-levels", "stand-random", "walk-levels", "walk-random", "walk-mismatch", "envelope")
_SUITE_IDS = {name: k for k, name in enumerate(SUITES)}
CHECK_PERIOD = 10  # ticks between fall checks / metric samples (the env's default control period)
ENVELOPE_DIRECTIONS = 16


@dataclasses.dataclass(frozen=True)
class Scenario:
    """One episode's conditions (JSON-serialisable)."""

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


def _pattern(spec: RobotSpec, name: str) -> Pattern:
    from .env import _cached_pattern

    return _cached_pattern(spec, name)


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


def make_suite(name: str, episodes: int, seed: int = 0, spec: RobotSpec | None = None) -> list[Scenario]:
    """The scenario list of suite ``name``: ``episodes`` per level for the level
    suites, in all for the others; ``envelope`` has 2 × 16 fixed scenarios."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; suites are: {', '.join(SUITES)}")
    if not (isinstance(episodes, int) and episodes >= 1):
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    spec = spec or hoap1()
    rng = np.random.default_rng([int(seed), _SUITE_IDS[name], 20021])
    out: list[Scenario] = []
    if name == "stand-levels":
        pat = _pattern(spec, "stand")
        for level in STAND_LEVELS:
            for _ in range(episodes):
                t, d = float(rng.uniform(1.0, 2.0)), float(rng.uniform(0, 2 * np.pi))
                out.append(Scenario(name, len(out), "stand", 5.0, (_push_dict(spec, pat, t, level, d, "jcap"),), level))
    elif name == "stand-random":
        pat = _pattern(spec, "stand")
        for _ in range(episodes):
            pushes, t = [], float(rng.uniform(1.0, 2.0))
            while t < 10.0 - 0.05:
                pushes.append(_push_dict(spec, pat, t, float(rng.uniform(0.25, 1.0)),
                                         float(rng.uniform(0, 2 * np.pi)), "jcap"))
                t += float(rng.uniform(1.0, 2.0))
            out.append(Scenario(name, len(out), "stand", 10.0, tuple(pushes)))
    elif name in ("walk-levels", "walk-random", "walk-mismatch"):
        pat = _pattern(spec, "walk")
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
                pushes, t = [], float(rng.uniform(1.0, 2.0))
                while t < dur - 0.05:
                    pushes.append(_push_dict(spec, pat, t, float(rng.uniform(0.1, 0.4)),
                                             float(rng.uniform(0, 2 * np.pi)), "jcap"))
                    t += float(rng.uniform(1.0, 2.0))
                out.append(Scenario(name, len(out), "walk", dur, tuple(pushes)))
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
            pat = _pattern(spec, pattern_name)
            if pattern_name == "stand":
                t, dur = 1.5, 4.0
            else:
                t, dur = _mid_single_support(pat), round(pat.duration + 1.0, 3)
            for k in range(ENVELOPE_DIRECTIONS):
                d = 2 * np.pi * k / ENVELOPE_DIRECTIONS
                out.append(Scenario(name, len(out), pattern_name, dur, (_push_dict(spec, pat, t, 1.0, d, "Ns"),), None))
    return out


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


def scenario_hash(scenarios: Iterable[Scenario]) -> str:
    """SHA-256 of the canonical JSON of a scenario list."""
    text = json.dumps([s.as_dict() for s in scenarios], sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def controller_names() -> list[str]:
    return [*CONTROLLERS, "joint_residual"]


def check_controller(name: str) -> None:
    """Raise a clear error for an unknown controller name or a missing agent file."""
    if name in CONTROLLERS or name == "joint_residual":
        return
    algo, sep, path = name.partition(":")
    if sep and algo in ("ppo", "sac"):
        from pathlib import Path

        if not Path(path).is_file():
            raise FileNotFoundError(f"agent file not found: {path} (controller {name!r})")
        return
    raise ValueError(f"unknown controller {name!r}; known: {', '.join(controller_names())}, ppo:PATH, sac:PATH")


# ---------------------------------------------------------------------- episodes
class _Monitor:
    """Metrics sampled every :data:`CHECK_PERIOD` ticks."""

    def __init__(self, spec: RobotSpec, pattern: Pattern):
        self.spec, self.pattern = spec, pattern
        self.max_com_error = 0.0
        self.min_zmp_margin = math.inf
        self.peak_torque = 0.0
        m = spec.template
        self.z0 = float(spec.stand_qpos[m.jnt_qposadr[m.body_jntadr[spec.trunk_body_id]] + 2])

    def sample(self, sim: Simulation) -> bool:
        """Record metrics; True if the robot has fallen."""
        meas = sim.measure()
        sample = self.pattern.sample(sim.tick)
        self.max_com_error = max(self.max_com_error, float(np.linalg.norm(meas.com - sample.com)))
        contact = meas.sole_force > 1e-3
        if contact.any() and np.isfinite(meas.zmp[0]):
            margin = support_margin(meas.sole_pos, meas.sole_rot, self.spec.sole_half_extents, contact, meas.zmp)
            self.min_zmp_margin = min(self.min_zmp_margin, margin)
        self.peak_torque = max(self.peak_torque, float(np.max(np.abs(sim.data.actuator_force))))
        return fallen(self.spec, sim.model, sim.data, self.z0)

    def result(self, fell: bool, t_fall: float | None, unstable: bool) -> dict:
        return {"fallen": bool(fell), "time_of_fall": t_fall, "sim_unstable": bool(unstable),
                "max_com_error": self.max_com_error,
                "min_zmp_margin": None if math.isinf(self.min_zmp_margin) else self.min_zmp_margin,
                "peak_joint_torque": self.peak_torque}


def _world_model(spec: RobotSpec, sc: Scenario):
    model = spec.make_model()
    if sc.mass_factors is not None:
        model.body_mass[:] *= np.asarray(sc.mass_factors)
    if sc.trunk_com_offset is not None:
        model.body_ipos[spec.trunk_body_id] += np.asarray(sc.trunk_com_offset)
    return model


def _run_analytic(name: str, sc: Scenario, spec: RobotSpec, pushes: list[dict]) -> dict:
    pattern = _pattern(spec, sc.pattern)
    sim = Simulation(spec, _world_model(spec, sc))
    for p in pushes:
        sim.schedule_push(Push(p["start"], tuple(p["impulse"]), p.get("duration", 0.05)))
    ctrl = make_controller(name, spec)
    ctrl.reset(sim.measure(), pattern.sample(0))
    mon = _Monitor(spec, pattern)
    n = int(round(sc.duration / sim.dt))
    try:
        for i in range(n):
            meas = sim.measure()
            theta, _ = ctrl.step(meas, pattern.sample(sim.tick), pattern.sample(sim.tick + 1))
            sim.step(theta)
            if (i + 1) % CHECK_PERIOD == 0 and mon.sample(sim):
                return mon.result(True, round(sim.time, 3), False)
    except SimulationUnstable:
        return mon.result(True, round(sim.time, 3), True)
    return mon.result(False, None, False)


def _run_env(name: str, sc: Scenario, spec: RobotSpec, pushes: list[dict]) -> dict:
    from .env import BalanceEnv

    if name == "joint_residual":
        agent, env_kwargs = None, {"action_mode": "joint_residual"}
    else:
        from agents.common import load_agent

        agent = load_agent(name)
        env_kwargs = dict(agent.env_kwargs)
        env_kwargs["action_mode"] = agent.action_mode
        period = env_kwargs.get("control_period", CHECK_PERIOD * 0.001)
        if abs(period - CHECK_PERIOD * 0.001) > 1e-12:
            raise ValueError(f"agent {name!r} was trained with control_period {period} s; the benchmark runs "
                             f"agents at {CHECK_PERIOD * 0.001} s")
    env_kwargs.update(pattern=sc.pattern, pushes=None, control_period=CHECK_PERIOD * 0.001,
                      episode_duration=sc.duration, world=None)
    env = BalanceEnv(robot=spec, **env_kwargs)
    options: dict[str, Any] = {"pushes": pushes}
    if sc.mass_factors is not None:
        options["mass_factors"] = list(sc.mass_factors)
    if sc.trunk_com_offset is not None:
        options["trunk_com_offset"] = list(sc.trunk_com_offset)
    obs, _ = env.reset(seed=0, options=options)
    mon = _Monitor(spec, env.pattern)
    zero = np.zeros(env.action_space.shape, np.float32)
    while True:
        action = zero if agent is None else agent.predict(obs)
        obs, _, term, trunc, info = env.step(action)
        if info["sim_unstable"]:
            return mon.result(True, round(env.sim.time, 3), True)
        if mon.sample(env.sim):
            return mon.result(True, round(env.sim.time, 3), False)
        if term or trunc:
            return mon.result(bool(term), round(env.sim.time, 3) if term else None, False)


def run_episode(controller: str, sc: Scenario, spec: RobotSpec | None = None,
                impulse_scale: float | None = None) -> dict:
    """Run one scenario with one controller; returns the episode's metrics.

    ``impulse_scale`` (envelope search) replaces the pushes' magnitude, in N·s."""
    spec = spec or hoap1()
    pushes = [dict(p) for p in sc.pushes]
    if impulse_scale is not None:
        for p in pushes:
            p["impulse"] = [impulse_scale * np.cos(p["direction"]), impulse_scale * np.sin(p["direction"]), 0.0]
    if controller in CONTROLLERS:
        return _run_analytic(controller, sc, spec, pushes)
    return _run_env(controller, sc, spec, pushes)


def envelope_search(controller: str, sc: Scenario, spec: RobotSpec | None = None,
                    hi: float = 5.0, tol: float = 0.05) -> dict:
    """Largest single push survived along the scenario's push direction (bisection)."""
    lo = 0.0
    if not run_episode(controller, sc, spec, impulse_scale=tol)["fallen"]:
        lo = tol
    else:
        return {"fallen": True, "critical_impulse": 0.0, "direction": sc.pushes[0]["direction"],
                "pattern": sc.pattern, "evaluations": 1}
    evaluations = 1
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        evaluations += 1
        if run_episode(controller, sc, spec, impulse_scale=mid)["fallen"]:
            hi = mid
        else:
            lo = mid
    return {"fallen": False, "critical_impulse": lo, "direction": sc.pushes[0]["direction"],
            "pattern": sc.pattern, "evaluations": evaluations}


# ---------------------------------------------------------------------- statistics
def wilson_interval(falls: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a fall rate (scipy's ``binomtest``)."""
    from scipy.stats import binomtest

    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(int(falls), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def critical_level(levels: list[float], rates: list[float], threshold: float = 0.5) -> float | None:
    """The level at which the fall rate first crosses ``threshold`` (linear
    interpolation between the levels); ``None`` if it never does, the first level if
    it is already above there."""
    pairs = sorted(zip(levels, rates))
    if not pairs:
        return None
    if pairs[0][1] >= threshold:
        return float(pairs[0][0])
    for (l0, r0), (l1, r1) in zip(pairs, pairs[1:]):
        if r0 < threshold <= r1:
            return float(l0 + (threshold - r0) * (l1 - l0) / (r1 - r0))
    return None


def summarize(records: list[dict], scenario_list_hash: str) -> dict:
    """Fall rates with Wilson intervals per controller and level, and critical levels.

    Refuses records from another scenario list (a different hash)."""
    bad = {r["scenario_hash"] for r in records if r["scenario_hash"] != scenario_list_hash}
    if bad:
        raise ValueError(f"results from different scenario lists cannot be compared: {sorted(bad)} vs "
                         f"{scenario_list_hash}")
    out: dict[str, Any] = {"scenario_hash": scenario_list_hash, "controllers": {}}
    by_ctrl: dict[str, list[dict]] = {}
    for r in sorted(records, key=lambda r: (r["controller"], r["index"])):
        by_ctrl.setdefault(r["controller"], []).append(r)
    for ctrl, recs in by_ctrl.items():
        entry: dict[str, Any] = {}
        if recs and "critical_impulse" in recs[0]:
            for pattern in sorted({r["pattern"] for r in recs}):
                sel = [r for r in recs if r["pattern"] == pattern]
                entry[pattern] = {"directions": [r["direction"] for r in sel],
                                  "critical_impulse": [r["critical_impulse"] for r in sel],
                                  "min": min(r["critical_impulse"] for r in sel),
                                  "mean": float(np.mean([r["critical_impulse"] for r in sel]))}
            out["controllers"][ctrl] = entry
            continue
        levels = sorted({r["level"] for r in recs if r["level"] is not None})
        groups = [(lv, [r for r in recs if r["level"] == lv]) for lv in levels] or [(None, recs)]
        rows = []
        for lv, sel in groups:
            n, k = len(sel), sum(r["fallen"] for r in sel)
            lo, hi = wilson_interval(k, n)
            impulses = [sum(math.hypot(*p["impulse"][:2]) for p in r["pushes"]) for r in sel if r["pushes"]]
            rows.append({"level": lv, "episodes": n, "falls": k, "fall_rate": k / n, "ci95": [lo, hi],
                         "mean_impulse": float(np.mean(impulses)) if impulses else None,
                         "mean_max_com_error": float(np.mean([r["max_com_error"] for r in sel]))})
        entry["levels"] = rows
        if levels:
            entry["critical_level"] = critical_level([r["level"] for r in rows], [r["fall_rate"] for r in rows])
        out["controllers"][ctrl] = entry
    return out


def markdown_table(summary: dict, suite: str) -> str:
    """The summary as a Markdown table (fall rate with its 95 % Wilson interval)."""
    ctrls = summary["controllers"]
    if suite == "envelope":
        lines = ["| controller | pattern | min critical impulse (N·s) | mean (N·s) |", "|---|---|---|---|"]
        for c, e in ctrls.items():
            for pattern, v in e.items():
                lines.append(f"| {c} | {pattern} | {v['min']:.2f} | {v['mean']:.2f} |")
        return "\n".join(lines)
    levels = sorted({row["level"] for e in ctrls.values() for row in e["levels"]}, key=lambda x: (x is None, x))
    unit = "× J_cap" if suite.startswith("stand") else "N·s"
    head = "| controller | " + " | ".join("all" if lv is None else f"{lv:g} {unit}" for lv in levels)
    if any(lv is not None for lv in levels):
        head += f" | critical ({unit}) |"
    else:
        head += " |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for c, e in ctrls.items():
        by = {row["level"]: row for row in e["levels"]}
        cells = []
        for lv in levels:
            row = by.get(lv)
            cells.append("–" if row is None else
                         f"{row['fall_rate']:.2f} [{row['ci95'][0]:.2f}, {row['ci95'][1]:.2f}] (n={row['episodes']})")
        line = f"| {c} | " + " | ".join(cells)
        if any(lv is not None for lv in levels):
            crit = e.get("critical_level")
            line += f" | {'> max' if crit is None else f'{crit:.2f}'} |"
        else:
            line += " |"
        lines.append(line)
    return "\n".join(lines)
