"""Diagnosis (issue 23, docs/diagnosis.md §6): what the tracking filter feeds back, per tick.

Runs one ``walk-soft-servo`` scenario of a development draw as ``evaluate.py`` does, with
a controller that has the tracking filter (``tracking_filter > 0``), and prints every
100 ms: the support foot, the filtered deviation ``d̂`` of the sensed COG from the
kinematic COG of ʳᵉᶠθ (mm, x / y), the kinematic COG's departure from the pattern's COG
(mm), the ZMP observer's offset (mm); then the RMS of ʳᵉᶠθ − ᶜᵐᵈθ per joint over
1.5–3 s (deg) and the largest step of ``d̂`` at a switch of the support foot against its
typical per-tick step.  Usage::

    python scripts/diagnose_tracking_trace.py SEED INDEX [CONTROLLER] [--seconds 4]
"""

from __future__ import annotations

import argparse

import numpy as np

from balance_env.benchmark.runner import CHECK_PERIOD, _world_sim
from balance_env.benchmark.suites import REPORTING_DRAWS, make_suite
from balance_env.controllers import make_controller
from balance_env.estimates import TrackingFilter, ZMPObserver
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.rollout import Rollout


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("seed", type=int)
    ap.add_argument("index", type=int)
    ap.add_argument("controller", nargs="?", default="cog_jacobian_robust")
    ap.add_argument("--seconds", type=float, default=4.0)
    a = ap.parse_args()
    if a.seed in REPORTING_DRAWS:
        raise SystemExit(f"suite seeds {REPORTING_DRAWS} are the reporting draws: diagnose on development draws only")
    spec = hoap1()
    sc = make_suite("walk-soft-servo", 40, a.seed, spec)[a.index]
    pat = named_pattern(spec, sc.pattern)
    sim, sense = _world_sim(sc, spec)
    ctrl = make_controller(a.controller, spec)
    tracking = ctrl.stage(TrackingFilter) if hasattr(ctrl, "stage") else None
    if tracking is None:
        raise SystemExit(f"{a.controller} has no tracking filter")
    observer = ctrl.stage(ZMPObserver)
    ro = Rollout(sim, ctrl, pat, sense=sense, check_period=CHECK_PERIOD)
    ro.reset()
    rows = []

    def on_tick(r, meas, theta):
        now = pat.sample(r.sim.tick)
        dev = tracking.deviation if tracking.deviation is not None else np.zeros(3)
        kin = tracking.kin if tracking.kin is not None else now.com
        obs = observer.offset if observer is not None else np.zeros(2)
        rows.append([r.sim.tick, 0 if now.support_foot == "right" else 1, *dev[:2], *(kin[:2] - now.com[:2]), *obs,
                     *(theta - pat.sample(r.sim.tick + 1).theta)])

    res = ro.run(min(sc.duration, a.seconds), on_tick=on_tick)
    t = np.array(rows)
    outcome = f"falls at {res.time_of_fall:.2f} s" if res.fell else "up"
    print(f"seed {a.seed} scenario {a.index} (kp × {sc.world['kp_scale']:.3f}) {a.controller}: {outcome} "
          f"over {a.seconds} s")
    print("    t foot   d̂ x    d̂ y (mm)   kin−pattern x  y (mm)   observer x  y (mm)")
    for b in t[::100]:
        print(f"{b[0] / 1000:5.2f} {'RL'[int(b[1])]}  {b[2] * 1e3:6.2f} {b[3] * 1e3:6.2f}      {b[4] * 1e3:6.2f} "
              f"{b[5] * 1e3:6.2f}      {b[6] * 1e3:6.2f} {b[7] * 1e3:6.2f}")
    sel = (t[:, 0] > 1500) & (t[:, 0] < 3000)
    rms = np.degrees(np.sqrt(np.mean(t[sel, 8:] ** 2, axis=0)))
    print("RMS ʳᵉᶠθ − ᶜᵐᵈθ over 1.5–3 s (deg):",
          ", ".join(f"{n} {v:.3f}" for n, v in sorted(zip(spec.joint_names, rms), key=lambda x: -x[1])[:6]))
    switch = np.flatnonzero(np.diff(t[:, 1]) != 0)
    step = np.abs(np.diff(t[:, 2:4], axis=0)).max(axis=1) * 1e3
    print(f"d̂ step at the {switch.size} support switches: max {step[switch].max():.4f} mm; per tick: median "
          f"{np.median(step):.4f}, p99 {np.percentile(step, 99):.4f} mm")


if __name__ == "__main__":
    main()
