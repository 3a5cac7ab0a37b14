"""Foot slip and yaw under pushes, for each contact preset of ``balance_env.world.CONTACT_MODES``.

Standing: the pure method (``cog_jacobian``) is pushed once at t = 0.5 s (50 ms pushes of
1, 2 and 2.4 N·s forward, left, backward, right) and run to t = 3 s; for every episode
that does not fall, each sole's horizontal displacement (mm) and yaw (deg) between t = 0
and the end, split by whether a sole lifted (its sensors read zero for a tick after the
push: a tip, after which the sole lands where it lands) or not (a no-tip push: any
displacement is creep).
Walking: the 10-step walk, unpushed and with a push at t = 2.0 s (0.4 N·s forward and
left, 0.9 N·s in the four directions); the falls, and for the walks that do not fall the slip of each sole while the
pattern has it on the floor (largest displacement from where it stood at the start of
that support phase, mm) and the trunk's final yaw against the pattern's (deg).
Slope: a statue (servo targets held at the standing posture) on a 5° and a 10° floor; its
soles' creep downhill between t = 1 s and 3 s (mm/s; the friction cone, μ = 1, would hold
it up to 45°).
Cost: wall time per simulated tick of an unpushed 2 s stand (median of 5, modes interleaved).

    MUJOCO_GL=egl .venv/bin/python scripts/measure_contact.py [--modes model,noslip] [--quick]

Prints a Markdown table (the one in CHANGELOG.md) and writes it as JSON with ``--json PATH``.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time

import numpy as np

from balance_env.controllers import make_controller
from balance_env.fileio import atomic_write
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sim import Push, Simulation
from balance_env.world import CONTACT_MODES, WorldSample, build_model

STAND_SIZES = (1.0, 2.0, 2.4)            # N·s, 50 ms pushes (forward no-tip limit of the nominal robot: 2.44)
STAND_DIRS = (0.0, 90.0, 180.0, 270.0)  # deg from +x (forward, left, backward, right)
WALK_PUSHES = (None, (0.4, 0.0), (0.4, 90.0)) + tuple((0.9, d) for d in STAND_DIRS)  # (N·s, deg) at t = 2 s


def _yaw(rot: np.ndarray) -> float:
    return math.degrees(math.atan2(rot[1, 0], rot[0, 0]))


def _sim(spec, mode):
    sample = WorldSample(contact=mode)
    return Simulation(spec, build_model(spec, sample), world=sample)


def stand_episode(spec, mode: str, size: float, direction: float) -> dict:
    sim = _sim(spec, mode)
    ro = Rollout(sim, make_controller("cog_jacobian", spec), named_pattern(spec, "stand"))
    d = math.radians(direction)
    ro.schedule(Push(0.5, (size * math.cos(d), size * math.sin(d), 0.0), 0.05))
    ro.reset()
    sites = list(spec.sole_site_ids)
    p0 = sim.data.site_xpos[sites, :2].copy()
    y0 = [_yaw(sim.data.site_xmat[s].reshape(3, 3)) for s in sites]
    lifted = [False]

    def on_tick(r, meas, theta):
        if r.sim.tick >= 500 and np.any(meas.sole_force < 1e-6):  # from the push on
            lifted[0] = True

    res = ro.run(3.0, on_tick=on_tick)
    p1 = sim.data.site_xpos[sites, :2]
    y1 = [_yaw(sim.data.site_xmat[s].reshape(3, 3)) for s in sites]
    return {"size": size, "direction": direction, "fell": bool(res.fell), "lifted": lifted[0],
            "slip_mm": float(1000 * np.max(np.linalg.norm(p1 - p0, axis=1))),
            "yaw_deg": float(max(abs(a - b) for a, b in zip(y1, y0)))}


def walk_episode(spec, mode: str, push) -> dict:
    sim = _sim(spec, mode)
    pattern = named_pattern(spec, "walk")
    ro = Rollout(sim, make_controller("cog_jacobian", spec), pattern)
    if push is not None:
        d = math.radians(push[1])
        ro.schedule(Push(2.0, (push[0] * math.cos(d), push[0] * math.sin(d), 0.0), 0.05))
    ro.reset()
    sites = list(spec.sole_site_ids)
    anchor = [None, None]
    slip = [0.0]

    def on_tick(r, meas, theta):
        contact = pattern.sample(r.sim.tick).contact
        for k, s in enumerate(sites):
            if contact[k]:
                p = r.sim.data.site_xpos[s, :2]
                if anchor[k] is None:
                    anchor[k] = p.copy()
                slip[0] = max(slip[0], float(np.linalg.norm(p - anchor[k])))
            else:
                anchor[k] = None

    res = ro.run(pattern.duration + 1.0, on_tick=on_tick)
    b = spec.trunk_body_id
    yaw_true = _yaw(sim.data.xmat[b].reshape(3, 3))
    return {"push": push, "fell": bool(res.fell), "time_of_fall": res.time_of_fall,
            "stance_slip_mm": 1000 * slip[0], "trunk_yaw_deg": abs(yaw_true)}


def slope_creep(spec, mode: str, degrees: float) -> float:
    """Downhill creep (mm/s) of a statue's right sole between t = 1 s and t = 3 s."""
    sample = WorldSample(slope_deg=degrees, contact=mode)
    sim = Simulation(spec, build_model(spec, sample), world=sample)
    s = spec.sole_site_ids[0]
    x = []
    for i in range(3000):
        sim.step(spec.stand_joint_angles)
        if i + 1 in (1000, 3000):
            x.append(float(sim.data.site_xpos[s, 0]))
    return 1000 * (x[1] - x[0]) / 2.0


def tick_costs(spec, modes, rounds: int = 5) -> dict[str, float]:
    """Median wall time (s) per tick of an unpushed 2 s stand, the modes interleaved
    round by round (so that a busy machine slows all of them alike)."""
    times = {m: [] for m in modes}
    for _ in range(rounds):
        for mode in modes:
            sim = _sim(spec, mode)
            ro = Rollout(sim, make_controller("cog_jacobian", spec), named_pattern(spec, "stand"))
            ro.reset()
            t0 = time.perf_counter()
            ro.run(2.0)
            times[mode].append((time.perf_counter() - t0) / 2000)
    return {m: statistics.median(t) for m, t in times.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", default=",".join(CONTACT_MODES), help="comma-separated contact presets")
    ap.add_argument("--quick", action="store_true", help="one push size, no walking")
    ap.add_argument("--no-walk", action="store_true", help="skip the walking episodes")
    ap.add_argument("--json", default=None, help="write the rows as JSON here")
    args = ap.parse_args(argv)
    spec = hoap1()
    modes = [m.strip() for m in args.modes.split(",") if m.strip()]
    bad = [m for m in modes if m not in CONTACT_MODES]
    if bad:
        ap.error(f"unknown contact mode(s) {bad}; allowed: {sorted(CONTACT_MODES)}")
    sizes = STAND_SIZES[-1:] if args.quick else STAND_SIZES
    rows = []
    costs = tick_costs(spec, modes)
    print("| contact | stand: survived | no-tip slip mm | no-tip yaw deg | tipped: shift mm | tipped: yaw deg | "
          "walk: falls | "
          "max stance slip mm | max trunk yaw deg | slope creep 5° / 10° mm/s | µs/tick |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for mode in modes:
        stand = [stand_episode(spec, mode, s, d) for s in sizes for d in STAND_DIRS]
        ok = [e for e in stand if not e["fell"]]
        walk = [] if (args.quick or args.no_walk) else [walk_episode(spec, mode, p) for p in WALK_PUSHES]
        cost = costs[mode]
        creep = [slope_creep(spec, mode, a) for a in (5.0, 10.0)]
        row = {"contact": mode, "stand": stand, "walk": walk, "slope_creep_mm_s": creep, "us_per_tick": 1e6 * cost}
        rows.append(row)
        flat = [e for e in ok if not e["lifted"]]
        tipped = [e for e in ok if e["lifted"]]
        slip = max((e["slip_mm"] for e in flat), default=math.nan)
        yaw = max((e["yaw_deg"] for e in flat), default=math.nan)
        t_slip = max((e["slip_mm"] for e in tipped), default=math.nan)
        t_yaw = max((e["yaw_deg"] for e in tipped), default=math.nan)
        wf = sum(e["fell"] for e in walk)
        up = [e for e in walk if not e["fell"]]
        ws = max((e["stance_slip_mm"] for e in up), default=math.nan)
        wy = max((e["trunk_yaw_deg"] for e in up), default=math.nan)
        print(f"| {mode} | {len(ok)}/{len(stand)} | {slip:.3f} ({len(flat)}) | {yaw:.4f} | {t_slip:.3f} "
              f"({len(tipped)}) | {t_yaw:.3f} | {wf}/{len(walk)} | "
              f"{ws:.3f} | {wy:.3f} | {creep[0]:.3f} / {creep[1]:.3f} | {1e6 * cost:.0f} |", flush=True)
    if args.json:
        atomic_write(args.json, json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
