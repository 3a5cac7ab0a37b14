"""Diagnosis (issue 12 §4): why balancers fall walking on soft servos (docs/diagnosis.md §5).

Runs scenarios of the ``walk-soft-servo`` suite (seed 0, 20 scenarios, as ``evaluate.py``
draws them) and prints, per controller: fell and when, the largest trunk yaw (deg), and
over 1–4.5 s the stance sole's mean tilt against the floor (deg), the share of stance ticks
with at most 2 of the sole's 4 corner sensors loaded (> 0.5 N), and the RMS of ʳᵉᶠθ − ᶜᵐᵈθ
(deg), and the RMS rate of the sensed COG's deviation from the kinematic COG of ʳᵉᶠθ
(the servos' tracking error seen at the COG, horizontal, mm/s; phase 1's derivative term
acts on it).  Usage: ``python scripts/diagnose_soft_walk.py [index,index,...] [controller ...]``
(default: scenarios 3 and 9; open_loop, cog_jacobian, cog_jacobian_soft,
cog_jacobian_filtered)."""

from __future__ import annotations

import sys

import numpy as np

from balance_env.balancer import _in_pattern_sole_frame
from balance_env.benchmark.suites import make_suite
from balance_env.controllers import make_controller
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sensors import sole_forces
from balance_env.sim import Simulation
from balance_env.world import WorldSample, build_model


def run(spec, scenario, name):
    pat = named_pattern(spec, scenario.pattern)
    world = WorldSample.from_dict(scenario.world)
    sim = Simulation(spec, build_model(spec, world), world=world)
    ro = Rollout(sim, make_controller(name, spec), pat)
    b = spec.trunk_body_id
    tilt, corners, dth, yaw, dev = [], [], [], [], []

    def on_tick(r, meas, theta):
        d = r.sim.data
        yaw.append(np.degrees(np.arctan2(d.xmat[b, 3], d.xmat[b, 0])))
        if not 1000 <= r.sim.tick <= 4500:
            return
        for k, f in enumerate(sole_forces(spec, d)):
            if f.sum() > 20.0:  # a stance sole
                corners.append(int((f > 0.5).sum()))
                tilt.append(np.degrees(np.arccos(min(1.0, meas.sole_rot[k][2, 2]))))
        dth.append(theta - pat.sample(r.sim.tick + 1).theta)
        now = pat.sample(r.sim.tick)
        k = 0 if now.support_foot == "right" else 1
        com = _in_pattern_sole_frame(meas.com, meas.sole_pos[k], meas.sole_rot[k], now.feet.pos[k], now.feet.rot[k])
        # open loop: ʳᵉᶠθ = ᶜᵐᵈθ, whose kinematic COG is the pattern's
        kin = now.com if r.last_record is None else r.last_record.com_ref
        dev.append(com[:2] - kin[:2])

    ro.reset()
    res = ro.run(scenario.duration, on_tick=on_tick)
    fell = f"falls {res.time_of_fall:5.2f} s" if res.fell else "up"
    edge = np.mean(np.array(corners) <= 2) * 100
    mod = np.degrees(np.sqrt(np.mean(np.square(dth))))
    rate = 1e3 * np.sqrt(np.mean(np.square(np.diff(np.array(dev), axis=0) / sim.dt), axis=0))
    return (f"{fell:14s} max |yaw| {np.max(np.abs(yaw)):5.1f} deg  stance tilt {np.mean(tilt):4.2f} deg  "
            f"<=2 corners {edge:5.1f} %  |ref-cmd| {mod:.2f} deg  tracking rate x {rate[0]:4.1f} y {rate[1]:4.1f} mm/s")


def main(argv):
    idx = [int(i) for i in argv[1].split(",")] if len(argv) > 1 else [3, 9]
    names = argv[2:] or ["open_loop", "cog_jacobian", "cog_jacobian_soft", "cog_jacobian_filtered"]
    spec = hoap1()
    suite = make_suite("walk-soft-servo", 20, 0, spec)
    for i in idx:
        print(f"## walk-soft-servo scenario {i}: kp x {suite[i].world['kp_scale']:.3f}")
        for name in names:
            print(f"   {name:28s} {run(spec, suite[i], name)}", flush=True)


if __name__ == "__main__":
    main(sys.argv)
