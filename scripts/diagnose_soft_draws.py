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

Usage::

    python scripts/diagnose_soft_draws.py --seeds 1,2 --controller cog_jacobian_robust \
        [--suite walk-model-push] [--indices 3,9] [--set tracking_filter=0.5 ...] [--workers 2]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp

import numpy as np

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


def run(args):
    suite, seed, index, name, overrides = args
    spec = hoap1()
    sc = make_suite(suite, default_episodes(suite), seed, spec)[index]
    pat = named_pattern(spec, sc.pattern)
    sim, sense = _world_sim(sc, spec)
    ro = Rollout(sim, make_controller(name, spec, **overrides), pat, sense=sense, check_period=CHECK_PERIOD)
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
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    if any(s in REPORTING_DRAWS for s in seeds):
        raise SystemExit(f"suite seeds {REPORTING_DRAWS} are the reporting draws: diagnose on development draws only")
    n = len(make_suite(a.suite, default_episodes(a.suite), seeds[0]))
    idx = [int(i) for i in a.indices.split(",")] if a.indices else list(range(n))
    overrides = {k: _parse(v) for k, v in (s.split("=", 1) for s in a.set)}
    tasks = [(a.suite, s, i, a.controller, overrides) for s in seeds for i in idx]
    with mp.get_context("fork").Pool(a.workers) as pool:
        rows = pool.map(run, tasks, chunksize=1)
    print(f"{a.suite} seeds {seeds}: {a.controller} {overrides}")
    print("seed idx kp_scale  outcome        max_yaw  tilt  mod_rms")
    for s, i, kp, fell, t, yw, tl, md in rows:
        out = f"falls {t:5.2f}" if fell else "up"
        print(f"{s:4d} {i:3d} {kp:8.3f}  {out:12s} {yw:7.1f} {tl:6.2f} {md:6.3f}")
    print("falls:", sum(r[3] for r in rows), "of", len(rows),
          "at", [(r[0], r[1]) for r in rows if r[3]])


if __name__ == "__main__":
    main()
