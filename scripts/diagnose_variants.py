"""Diagnosis (issue 12 §4): the pure method and its variants in the worlds where it is weak.

Every run is deterministic (no random draw).  Worlds are built by hand here (a copy of
the nominal model, edited, then ``mj_setConst``), independent of the env's world builder:

* ``nominal``: HOAP-1 as modelled;
* ``light trunk``: trunk mass and inertia ×0.8;
* ``kp 500``: every servo at kp 500 N·m/rad (nominal 2000), kv/kp kept;
* ``COM +20 x`` / ``COM +20 y``: the trunk's COM 20 mm forward / to the left.

Sensing is the oracle (``oracle``) or the nominal-model estimate (``estimated``,
:mod:`balance_env.sensing`).  Per run: fell and when; standing, the true COG's
horizontal RMS error against the pattern after the first second (mm) and the measured
ZMP's x RMS against the pattern's (mm, the heel-to-toe rocking); walking, the distance
walked (trunk x, m; the pattern's is 0.36).  Pushes: ``push -x 2.0`` is a 2.0 N·s
backward push of 50 ms at t = 1 s.

Usage: ``python scripts/diagnose_variants.py [controller ...]`` (default: open loop, the
pure method and its issue-12 variants).  About 3 minutes on one core."""

from __future__ import annotations

import sys

import mujoco
import numpy as np

from balance_env.controllers import make_controller
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sensing import make_sensor
from balance_env.sim import Push, Simulation

CONTROLLERS = ("open_loop", "cog_jacobian", "cog_jacobian_zrel", "cog_jacobian_soft", "cog_jacobian_zmp",
               "cog_jacobian_robust")


def world(spec, kind):
    m = spec.make_model()
    b = spec.trunk_body_id
    if kind == "light trunk":
        m.body_mass[b] *= 0.8
        m.body_inertia[b] *= 0.8
    elif kind == "kp 500":
        ratio = 500.0 / m.actuator_gainprm[:, 0]
        m.actuator_gainprm[:, 0] = 500.0
        m.actuator_biasprm[:, 1] = -500.0
        m.actuator_biasprm[:, 2] *= ratio
    elif kind == "COM +20 x":
        m.body_ipos[b] += (0.02, 0.0, 0.0)
    elif kind == "COM +20 y":
        m.body_ipos[b] += (0.0, 0.02, 0.0)
    elif kind != "nominal":
        raise ValueError(kind)
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


CASES = [  # (world, sensing, pattern, seconds, push impulse or None)
    ("nominal", "oracle", "stand", 4.0, None),
    ("nominal", "oracle", "walk", 12.0, None),
    ("nominal", "oracle", "stand", 3.0, (-2.3, 0.0, 0.0)),
    ("light trunk", "oracle", "stand", 5.0, None),
    ("light trunk", "oracle", "walk", 12.0, None),
    ("kp 500", "oracle", "stand", 4.0, None),
    ("kp 500", "oracle", "stand", 3.0, (-2.0, 0.0, 0.0)),
    ("kp 500", "oracle", "walk", 12.0, None),
    ("COM +20 x", "oracle", "stand", 4.0, None),
    ("COM +20 x", "estimated", "stand", 6.0, None),
    ("COM +20 y", "oracle", "walk", 12.0, None),
    ("COM +20 y", "estimated", "walk", 12.0, None),
    ("light trunk", "estimated", "walk", 12.0, None),
]


def run(spec, case, name):
    kind, sensing, pattern, seconds, push = case
    pat = named_pattern(spec, pattern)
    sim = Simulation(spec, world(spec, kind))
    ro = Rollout(sim, make_controller(name, spec), pat, sense=make_sensor(spec, sensing))
    if push is not None:
        ro.schedule(Push(1.0, push))
    rows = []
    x0 = float(sim.data.xpos[spec.trunk_body_id, 0])

    def on_check(r, st):
        if r.sim.tick >= 1000:
            s = pat.sample(r.sim.tick)
            true = r.sim.measure()
            rows.append(((true.com - s.com)[:2] * 1e3, (true.zmp[0] - s.zmp[0]) * 1e3))

    ro.reset()
    res = ro.run(seconds, on_check=on_check)
    fell = f"falls {res.time_of_fall:5.2f} s" if res.fell else "up"
    if pattern == "walk":
        return f"{fell:14s} walked {float(sim.data.xpos[spec.trunk_body_id, 0]) - x0:5.2f} m"
    e = np.array([r[0] for r in rows]) if rows else np.zeros((1, 2))
    z = np.array([r[1] for r in rows if np.isfinite(r[1])] or [np.nan])
    return f"{fell:14s} COG {np.sqrt(np.mean(np.sum(e ** 2, 1))):6.2f} mm  ZMPx {np.sqrt(np.mean(z ** 2)):6.2f} mm"


def main(argv):
    names = argv[1:] or CONTROLLERS
    spec = hoap1()
    for case in CASES:
        kind, sensing, pattern, seconds, push = case
        label = f"{kind}, {sensing}, {pattern}" + (f", push {push[0]:+.1f} N·s x" if push else "")
        print(f"## {label}")
        for name in names:
            print(f"   {name:22s} {run(spec, case, name)}", flush=True)


if __name__ == "__main__":
    main(sys.argv)
