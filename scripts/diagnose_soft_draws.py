"""Diagnosis (issue 23, docs/diagnosis.md §6): a suite's scenarios on development draws,
as the benchmark runs them.

Runs the scenarios of ``--suite`` (default ``walk-soft-servo``; ``evaluate.py``'s default
episode count) of the given suite seeds exactly as ``evaluate.py`` does (the scenario's
world, its estimated sensing, the runner's sensor generator, its pushes, a fall check
every 10 ms), for a named controller with optional :class:`BalancerConfig` overrides, and
prints per scenario: the servo ``kp_scale`` (1 where the world has none), fell and when,
the largest trunk yaw (deg), the stance sole's mean tilt from 1 s to the end of the
pattern (deg), and the RMS of ʳᵉᶠθ − ᶜᵐᵈθ (deg); then the falls.  Development draws
only (issue 23's split, ``balance_env.benchmark.suites.DEVELOPMENT_DRAWS``): it refuses
the reporting seeds.

``--max-kp S`` runs only the scenarios whose servos are softer than ``kp × S`` (every
soft-servo fall is below kp × 0.3).  ``--damping C`` wraps the controller, whatever it is
(open loop too), in the target-side servo damping of ``BalancerConfig.servo_damping``:
its targets minus ``C (θ̇_measured − θ̇_targets)`` (docs/diagnosis.md §7).

Usage::

    python scripts/diagnose_soft_draws.py --seeds 1,2 --controller cog_jacobian_robust \
        [--suite walk-model-push] [--indices 3,9] [--set tracking_filter=0.5 ...] [--workers 2] \
        [--max-kp 0.3] [--damping 0.012]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np

from balance_env.balancer import _damp_targets
from balance_env.benchmark.cli import default_episodes
from balance_env.benchmark.runner import CHECK_PERIOD, _world_sim
from balance_env.benchmark.suites import REPORTING_DRAWS, make_suite
from balance_env.controllers import make_controller
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sensors import sole_forces
from balance_env.sim import Push


def _parse(v: str):
    for f in (int, float):
        try:
            return f(v)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(v, v)


class Damped:
    """Any controller's targets with the target-side servo damping ``c`` (s)."""

    def __init__(self, inner, c: float, spec, dt: float = 0.001):
        self.inner, self.c, self.dt, self.spec, self.prev = inner, c, dt, spec, None

    def reset(self, meas, sample):
        self.prev = None
        self.inner.reset(meas, sample)

    def step(self, meas, now, nxt, **kw):
        theta, rec = self.inner.step(meas, now, nxt, **kw)
        theta = np.array(theta, dtype=float)
        prev = theta if self.prev is None else self.prev
        self.prev = theta
        return _damp_targets(theta, prev, np.asarray(meas.dtheta, dtype=float), self.c / self.dt, self.c,
                             self.spec.lower, self.spec.upper), rec


def run(args):
    suite, seed, index, name, overrides, damping = args
    spec = hoap1()
    sc = make_suite(suite, default_episodes(suite), seed, spec)[index]
    pat = named_pattern(spec, sc.pattern)
    sim, sense = _world_sim(sc, spec)
    ctrl = make_controller(name, spec, **overrides)
    if damping:
        ctrl = Damped(ctrl, damping, spec)
    ro = Rollout(sim, ctrl, pat, sense=sense, check_period=CHECK_PERIOD)
    for p in sc.pushes:
        ro.schedule(Push(p["start"], tuple(p["impulse"]), p.get("duration", 0.05)))
    ro.reset()
    b = spec.trunk_body_id
    yaw, tilt, dth = [0.0], [], []
    end = (pat.duration if pat.duration > 1.0 else sc.duration) * 1000  # a standing pattern is one sample

    def on_tick(r, meas, theta):
        d = r.sim.data
        yaw.append(abs(np.degrees(np.arctan2(d.xmat[b, 3], d.xmat[b, 0]))))
        if 1000 <= r.sim.tick <= end:
            for k, f in enumerate(sole_forces(spec, d)):
                if f.sum() > 20.0:  # a stance sole
                    tilt.append(np.degrees(np.arccos(min(1.0, d.site_xmat[spec.sole_site_ids[k], 8]))))
            dth.append(theta - pat.sample(r.sim.tick + 1).theta)

    res = ro.run(sc.duration, on_tick=on_tick)
    mod = float(np.degrees(np.sqrt(np.mean(np.square(dth))))) if dth else 0.0
    return (seed, index, float((sc.world or {}).get("kp_scale", 1.0)), bool(res.fell),
            round(res.time_of_fall, 2) if res.fell else None, max(yaw), float(np.mean(tilt)) if tilt else 0.0, mod)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default="walk-soft-servo")
    ap.add_argument("--seeds", default="1,2")
    ap.add_argument("--indices", default=None)
    ap.add_argument("--controller", default="cog_jacobian_robust")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-kp", type=float, default=None, help="only servos softer than kp × this")
    ap.add_argument("--damping", type=float, default=0.0, help="target-side servo damping c (s)")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    if any(s in REPORTING_DRAWS for s in seeds):
        raise SystemExit(f"suite seeds {REPORTING_DRAWS} are the reporting draws: diagnose on development draws only")
    n = len(make_suite(a.suite, default_episodes(a.suite), seeds[0]))
    idx = [int(i) for i in a.indices.split(",")] if a.indices else list(range(n))
    overrides = {k: _parse(v) for k, v in (s.split("=", 1) for s in a.set)}
    tasks = []
    for s in seeds:
        scenarios = make_suite(a.suite, default_episodes(a.suite), s)
        for i in idx:
            kp = float((scenarios[i].world or {}).get("kp_scale", 1.0))
            if a.max_kp is None or kp < a.max_kp:
                tasks.append((a.suite, s, i, a.controller, overrides, a.damping))
    with mp.get_context("fork").Pool(a.workers) as pool:
        rows = pool.map(run, tasks, chunksize=1)
    extra = f" + servo damping {a.damping} s" if a.damping else ""
    extra += f", kp × < {a.max_kp}" if a.max_kp is not None else ""
    print(f"{a.suite} seeds {seeds}: {a.controller} {overrides}{extra}")
    print("seed idx kp_scale  outcome        max_yaw  tilt  mod_rms")
    for s, i, kp, fell, t, yw, tl, md in rows:
        out = f"falls {t:5.2f}" if fell else "up"
        print(f"{s:4d} {i:3d} {kp:8.3f}  {out:12s} {yw:7.1f} {tl:6.2f} {md:6.3f}")
    print("falls:", sum(r[3] for r in rows), "of", len(rows),
          "at", [(r[0], r[1]) for r in rows if r[3]])
    print(f"mean of the largest trunk yaw: {np.mean([r[5] for r in rows]):.1f} deg")


if __name__ == "__main__":
    main()
