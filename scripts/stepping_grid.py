"""Standing push grids for the stepping layer (issue 21): fall rates per direction and level.

Per push direction (8 by default) and level (a factor of the statue's critical push in
that direction, ``balance_env.capturability.HOAP1_STATUE_LEVELS``), ``--episodes``
scenarios: the standing pattern, one 50 ms trunk push at a random time U[1, 2] s, the
suites' realistic world (``SUITE_WORLD``: recommended contact, estimated sensing) with the
servos' 5 rad/s speed limit on, 2.5 s after the push; every controller runs the same
scenarios (paired).  A scenario is drawn from ``default_rng([seed, direction index, level
index, k])``.  Prints a fall-count table per controller and the critical level (the level
below the first one where at least half fall); ``--json`` writes every outcome.

Development use only (the levels of the stepping suites are frozen from such grids on the
development seeds 0–4; reporting seeds are for the issue's acceptance run).

Usage::

    python scripts/stepping_grid.py --controllers cog_jacobian,cog_jacobian_damped_step \
        [--directions 0,45,...] [--factors 1.0,1.1,...] [--episodes 4] [--seed 0] [--workers 2] \
        [--set swing_time=0.2 ...] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time

import numpy as np

from balance_env.benchmark.suites import SUITE_WORLD
from balance_env.capturability import HOAP1_STATUE_LEVELS
from balance_env.controllers import make_controller
from balance_env.episode import assemble
from balance_env.patterns import named_pattern
from balance_env.pushes import make_push
from balance_env.robot import hoap1

FACTORS = (1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6)


def _parse(v: str):
    for f in (int, float):
        try:
            return f(v)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(v, v)


def scenario(seed: int, di: int, fi: int, k: int) -> tuple[float, int]:
    """(push start time, sensor seed) of one scenario."""
    rng = np.random.default_rng([seed, di, fi, k])
    return float(rng.uniform(1.0, 2.0)), int(rng.integers(2**31))


def run(job) -> tuple[bool, int]:
    name, deg, impulse, start, sensor_seed, options = job
    spec = hoap1()
    pat = named_pattern(spec, "stand")
    push, _ = make_push(spec, pat, start, impulse, float(np.deg2rad(deg)), "Ns", 0.05)
    ctrl = make_controller(name, spec, **(options if name.endswith("_step") else {}))
    ep = assemble(spec, pat, ctrl, {**SUITE_WORLD, "joint_speed_limit": 5.0},
                  sensor_rng=np.random.default_rng(sensor_seed), scripted=[push])
    ep.rollout.reset()
    r = ep.rollout.run(start + 2.5)
    steps = getattr(getattr(ctrl, "state", None), "steps", 0)
    return bool(r.fell), int(steps)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controllers", default="cog_jacobian,cog_jacobian_damped,cog_jacobian_damped_step")
    ap.add_argument("--directions", default="0,45,90,135,180,225,270,315",
                    help="degrees (statue levels exist for these)")
    ap.add_argument("--factors", default=",".join(map(str, FACTORS)), help="levels, times the statue's critical push")
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="StepConfig overrides (the _step controllers)")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    names = a.controllers.split(",")
    degs = [float(d) for d in a.directions.split(",")]
    facs = [float(f) for f in a.factors.split(",")]
    unknown = [d for d in degs if d not in HOAP1_STATUE_LEVELS]
    if unknown:
        ap.error(f"--directions: no statue level for {unknown}; known: {sorted(HOAP1_STATUE_LEVELS)}")
    options = dict(kv.split("=", 1) for kv in a.set)
    options = {k: _parse(v) for k, v in options.items()}
    cells = [(di, d, fi, f, k) for di, d in enumerate(degs) for fi, f in enumerate(facs) for k in range(a.episodes)]
    jobs = []
    for name in names:
        for di, d, fi, f, k in cells:
            start, sseed = scenario(a.seed, di, fi, k)
            jobs.append((name, d, HOAP1_STATUE_LEVELS[d] * f, start, sseed, options))
    t0 = time.time()
    with mp.get_context("fork").Pool(a.workers) as pool:
        out = pool.map(run, jobs, chunksize=1)
    print(f"{len(jobs)} episodes in {time.time() - t0:.0f} s; seed {a.seed}, {a.episodes} per cell, "
          f"options {options or '{}'}; falls of {a.episodes} per level (× statue level)")
    results = {}
    i = 0
    for name in names:
        rows = {}
        for d in degs:
            falls, steps = [], []
            for _fi in range(len(facs)):
                cell = out[i:i + a.episodes]
                i += a.episodes
                falls.append(sum(f for f, _ in cell))
                steps.append(sum(s for _, s in cell))
            first = next((facs[j] for j, n in enumerate(falls) if 2 * n >= a.episodes), None)
            below = [f for f in facs if first is None or f < first]
            crit = below[-1] if below else None
            rows[d] = {"falls": falls, "steps": steps, "critical_factor": crit,
                       "critical_Ns": None if crit is None else round(crit * HOAP1_STATUE_LEVELS[d], 3)}
        results[name] = rows
        print(f"\n{name}   levels: {' '.join(f'{f:4.2f}' for f in facs)}")
        for d, row in rows.items():
            crit = ("–" if row["critical_factor"] is None
                    else f"{row['critical_factor']:.2f}× ({row['critical_Ns']:.2f} N·s)")
            print(f"  {d:5.0f}°  " + " ".join(f"{n:4d}" for n in row["falls"]) + f"   critical {crit}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"factors": facs, "episodes": a.episodes, "seed": a.seed, "options": options,
                       "results": {n: {str(d): r for d, r in rows.items()} for n, rows in results.items()}},
                      f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
