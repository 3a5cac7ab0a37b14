"""Diagnosis (issue 12 §4): the pure method on a robot whose trunk is 20 % lighter.

Standing, oracle sensing, trunk mass and inertia ×0.8 (consistent: ``mj_setConst``).
Prints, every second: the true COG minus the pattern COG (mm, x y z), the measured ZMP
minus the true COG's ground point (mm), the knee angles of ʳᵉᶠθ (deg) and phase 2's
limited joints.  Usage: ``python scripts/diagnose_light_trunk.py [controller] [pattern]
[seconds] [trunk_mass_factor]``, or ``--response [trunk_mass_factor]`` for the
response of the true COG to phase 2's referential displacement (:func:`response_matrix`)."""

from __future__ import annotations

import sys

import mujoco
import numpy as np

from balance_env.controllers import make_controller
from balance_env.patterns import named_pattern
from balance_env.phase2 import WholeBodySolver
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sim import Simulation


def light_trunk_model(spec, factor):
    m = spec.make_model()
    b = spec.trunk_body_id
    m.body_mass[b] *= factor
    m.body_inertia[b] *= factor
    mujoco.mj_setConst(m, mujoco.MjData(m))
    return m


def response_matrix(spec, model, eps=1e-4):
    """How the world's COG (relative to the right sole, sole frame) moves per metre of
    referential COG displacement that phase 2 realises through the nominal model, standing
    (3×3: column j is the response to a displacement along axis j)."""
    pat = named_pattern(spec, "stand")
    s = pat.sample(0)
    solver = WholeBodySolver(spec, spec.joint_group("whole_body"), np.ones(spec.n_joints))
    out = np.empty((2, 3, 3))
    for w, mdl in enumerate((spec.nominal_model, model)):
        d = mujoco.MjData(mdl)
        for j in range(3):
            dx = np.zeros(3)
            dx[j] = eps
            theta = solver.solve(spec.stand_joint_angles.copy(), s.theta, dx, "right", s.feet).theta_ref
            cols = []
            for th in (spec.stand_joint_angles, theta):
                d.qpos[:] = spec.stand_qpos
                d.qpos[spec.qpos_adr] = th
                mujoco.mj_kinematics(mdl, d)
                mujoco.mj_comPos(mdl, d)
                k = spec.sole_site_ids[0]
                R = d.site_xmat[k].reshape(3, 3)
                cols.append(R.T @ (d.subtree_com[spec.root_body_id] - d.site_xpos[k]))
            out[w, :, j] = (cols[1] - cols[0]) / eps
    return out


def main(argv):
    if len(argv) > 1 and argv[1] == "--response":
        spec = hoap1()
        r = response_matrix(spec, light_trunk_model(spec, float(argv[2]) if len(argv) > 2 else 0.8))
        print("COG response to phase 2's referential displacement (nominal, then world):")
        print(np.array2string(r[0], precision=3, suppress_small=True))
        print(np.array2string(r[1], precision=3, suppress_small=True))
        return
    name = argv[1] if len(argv) > 1 else "cog_jacobian"
    pat_name = argv[2] if len(argv) > 2 else "stand"
    seconds = float(argv[3]) if len(argv) > 3 else 10.0
    factor = float(argv[4]) if len(argv) > 4 else 0.8
    spec = hoap1()
    pat = named_pattern(spec, pat_name)
    sim = Simulation(spec, light_trunk_model(spec, factor))
    ro = Rollout(sim, make_controller(name, spec), pat)
    knees = [i for i, n in enumerate(spec.joint_names) if "knee" in n]
    print(f"{name}, {pat_name}, trunk mass x{factor}: total {sim.model.body_subtreemass[1]:.3f} kg "
          f"(nominal {spec.total_mass:.3f})")
    print("  t   COG-pattern (mm)      ZMP-COG (mm)   knees ref (deg)  limited")
    errs = []

    def on_check(r, st):
        m = st.meas
        s = pat.sample(r.sim.tick)
        e = (m.com - s.com) * 1e3
        errs.append(e)
        if r.sim.tick % 1000 == 0:
            z = (m.zmp - m.com)[:2] * 1e3
            lim = r.last_record.limited if r.last_record is not None else []
            print(f"{r.sim.time:4.1f}  {e[0]:6.2f} {e[1]:6.2f} {e[2]:6.2f}   {z[0]:6.2f} {z[1]:6.2f}   "
                  f"{np.rad2deg(r.last_theta[knees]).round(2)}  {[spec.joint_names[j] for j in lim]}")

    ro.reset()
    res = ro.run(seconds, on_check=on_check)
    errs = np.array(errs)
    xy = np.linalg.norm(errs[:, :2], axis=1)
    print(f"fell={res.fell} at {res.time_of_fall}; horizontal COG error max {xy.max():.2f} mm, "
          f"RMS {np.sqrt(np.mean(xy ** 2)):.2f} mm; final z error {errs[-1, 2]:.2f} mm")


if __name__ == "__main__":
    main(sys.argv)

