"""Diagnosis (issue 12 §4): per-tick trace of a walk-soft-servo scenario for one controller.

Saves an ``.npz`` with, per tick: time, support phase, support foot, stance-sole roll and
pitch against the floor (deg, signed), measured ZMP, phase 1's referential ZMP, the
pattern's ZMP, the measured COG (phase 1's frame), the pattern's COG, the kinematic COG of
ʳᵉᶠθ (``com_kin``; open loop: the pattern's), ʳᵉᶠθ, the measured θ and the pattern's θ,
trunk yaw.  Usage:
``python scripts/diagnose_soft_walk_trace.py INDEX CONTROLLER OUT.npz [key=value ...]``
(overrides are BalancerConfig fields; numbers are parsed as floats)."""

from __future__ import annotations

import sys

import numpy as np

from balance_env.balancer import _in_pattern_sole_frame
from balance_env.benchmark.suites import make_suite
from balance_env.controllers import make_controller
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sim import Simulation
from balance_env.world import WorldSample, build_model


def _parse(v):
    try:
        return float(v)
    except ValueError:
        return {"True": True, "False": False}.get(v, v)


def trace(spec, scenario, name, duration=None, **overrides):
    pat = named_pattern(spec, scenario.pattern)
    world = WorldSample.from_dict(scenario.world)
    sim = Simulation(spec, build_model(spec, world), world=world)
    ctrl = make_controller(name, spec, **overrides)
    ro = Rollout(sim, ctrl, pat)
    b = spec.trunk_body_id
    out = {k: [] for k in ("t", "support", "foot", "roll", "pitch", "zmp", "zmp_ref", "zmp_cmd", "com", "com_cmd",
                           "theta_ref", "theta", "theta_cmd", "yaw", "sole_force", "com_true", "dx", "com_kin")}

    def on_tick(r, meas, theta):
        d = r.sim.data
        now = pat.sample(r.sim.tick)
        k = 0 if now.support_foot == "right" else 1
        R = meas.sole_rot[k]
        out["t"].append(meas.t)
        out["support"].append(now.support)
        out["foot"].append(k)
        out["roll"].append(np.degrees(np.arctan2(R[2, 1], R[2, 2])))
        out["pitch"].append(np.degrees(-np.arcsin(np.clip(R[2, 0], -1, 1))))
        out["zmp"].append(meas.zmp.copy())
        out["zmp_cmd"].append(now.zmp.copy())
        rec = r.last_record
        out["zmp_ref"].append(rec.zmp_ref.copy() if rec is not None else now.zmp.copy())
        out["dx"].append(rec.dx.copy() if rec is not None else np.zeros(3))
        out["com_kin"].append(rec.com_ref.copy() if rec is not None else now.com.copy())
        out["com_true"].append(meas.com.copy())
        if hasattr(ctrl, "stages"):  # a balancer: phase 1's support-sole frame
            c = _in_pattern_sole_frame(meas.com, meas.sole_pos[k], meas.sole_rot[k], now.feet.pos[k], now.feet.rot[k])
        else:
            c = meas.com.copy()
        out["com"].append(c)
        out["com_cmd"].append(now.com.copy())
        out["theta_ref"].append(theta.copy())
        out["theta"].append(meas.theta.copy())
        out["theta_cmd"].append(pat.sample(r.sim.tick + 1).theta.copy())
        out["yaw"].append(np.degrees(np.arctan2(d.xmat[b, 3], d.xmat[b, 0])))
        out["sole_force"].append(meas.sole_force.copy())

    ro.reset()
    res = ro.run(duration or scenario.duration, on_tick=on_tick)
    arrays = {k: np.array(v) for k, v in out.items()}
    arrays["fell"] = np.array(res.fell)
    arrays["time_of_fall"] = np.array(res.time_of_fall if res.fell else np.nan)
    return arrays


def main(argv):
    idx, name, path = int(argv[1]), argv[2], argv[3]
    overrides = dict(a.split("=", 1) for a in argv[4:])
    overrides = {k: _parse(v) for k, v in overrides.items()}
    spec = hoap1()
    suite = make_suite("walk-soft-servo", 40, 0, spec)
    arrays = trace(spec, suite[idx], name, **overrides)
    np.savez(path, joint_names=np.array(spec.joint_names), **arrays)
    print(name, overrides, "fell", bool(arrays["fell"]), arrays["time_of_fall"])


if __name__ == "__main__":
    main(sys.argv)
