"""Diagnosis (issue 12 §4): the pure method on soft servos (kp 500 instead of 2000, kv/kp kept).

For each controller and vertical gain, standing (5 s) and walking (12 s), oracle sensing:
whether it falls, the true COG's horizontal error against the pattern (RMS and max, mm),
its final vertical error (mm) and the RMS of the measured ZMP's x against the pattern's
(mm, the heel-to-toe rocking).  Usage: ``python scripts/diagnose_soft_servos.py [kp]``."""

from __future__ import annotations

import sys

import numpy as np

from balance_env.balancer import Balancer
from balance_env.controllers import make_controller
from balance_env.patterns import named_pattern
from balance_env.phase1 import PendulumGains
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sim import Simulation


def soft_servo_model(spec, kp):
    """Every position servo at stiffness ``kp`` (N·m/rad), damping scaled to keep kv/kp."""
    m = spec.make_model()
    ratio = kp / m.actuator_gainprm[:, 0]
    m.actuator_gainprm[:, 0] = kp
    m.actuator_biasprm[:, 1] = -kp
    m.actuator_biasprm[:, 2] *= ratio
    return m


def run(spec, model, controller, pattern, seconds):
    pat = named_pattern(spec, pattern)
    ro = Rollout(Simulation(spec, model), controller, pat)
    rows = []

    def on_check(r, st):
        s = pat.sample(r.sim.tick)
        rows.append(np.concatenate([(st.meas.com - s.com) * 1e3, (st.meas.zmp[:1] - s.zmp[:1]) * 1e3]))

    ro.reset()
    res = ro.run(seconds, on_check=on_check)
    e = np.array(rows)
    xy = np.linalg.norm(e[:, :2], axis=1)
    zx = e[np.isfinite(e[:, 3]), 3]
    return res, float(np.sqrt(np.mean(xy ** 2))), float(xy.max()), float(e[-1, 2]), float(np.sqrt(np.mean(zx ** 2)))


def main(argv):
    kp = float(argv[1]) if len(argv) > 1 else 500.0
    spec = hoap1()
    h = Balancer(spec)._stand_com_height()
    print(f"servos kp {kp:g} (nominal 2000), kv/kp kept; oracle sensing")
    print("pattern  controller            fell  t_fall  COG xy RMS/max (mm)  z end (mm)  ZMPx RMS (mm)")
    for pattern, seconds in (("stand", 5.0), ("walk", 12.0)):
        for label, make in (
            ("open_loop", lambda: make_controller("open_loop", spec)),
            ("cog_jacobian", lambda: make_controller("cog_jacobian", spec)),
            ("cog_jacobian kz=0", lambda: make_controller("cog_jacobian", spec,
                                                          gains=PendulumGains.critically_damped(h, kz=0.0))),
        ):
            res, rms, mx, zend, zmp = run(spec, soft_servo_model(spec, kp), make(), pattern, seconds)
            print(f"{pattern:6s}  {label:20s}  {res.fell!s:5s} {res.time_of_fall or 0:6.2f}  {rms:8.2f} {mx:8.2f}"
                  f"  {zend:9.2f}  {zmp:9.2f}", flush=True)


if __name__ == "__main__":
    main(sys.argv)
