"""Per-tick cost of the balancer against a bare ``mj_step`` of the same model.

Prints, for each controller variant, the median and 95th percentile (µs) of one
``Balancer.step`` call in closed loop (HOAP-1 standing, 1 kHz), of the measurement read
(``Simulation.measure``) and of a bare ``mujoco.mj_step`` of the same model, all measured
in this one run after a warm-up, and the ratio balancer / mj_step.

    python benchmarks/bench_control.py [--ticks 5000]
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np

from balance_env.controllers import CONTROLLERS, make_controller
from balance_env.pattern import standing_pattern
from balance_env.robot import hoap1
from balance_env.sim import Simulation


def _stats(ns: list[int]) -> tuple[float, float]:
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(a)), float(np.percentile(a, 95))


def bench_mj_step(spec, ticks: int, warmup: int) -> tuple[float, float]:
    model = spec.make_model()
    data = mujoco.MjData(model)
    data.qpos[:] = spec.stand_qpos
    data.ctrl[spec.actuator_ids] = spec.stand_joint_angles
    mujoco.mj_forward(model, data)
    out = []
    pc = time.perf_counter_ns
    for i in range(warmup + ticks):
        t0 = pc()
        mujoco.mj_step(model, data)
        t1 = pc()
        if i >= warmup:
            out.append(t1 - t0)
    return _stats(out)


def bench_balancer(spec, name: str, ticks: int, warmup: int):
    pattern = standing_pattern(spec)
    sim = Simulation(spec)
    ctrl = make_controller(name, spec)
    ctrl.reset(sim.measure(), pattern.sample(0))
    t_ctrl, t_meas = [], []
    pc = time.perf_counter_ns
    for i in range(warmup + ticks):
        t0 = pc()
        meas = sim.measure()
        t1 = pc()
        theta, _ = ctrl.step(meas, pattern.sample(i), pattern.sample(i + 1))
        t2 = pc()
        sim.step(theta)
        if i >= warmup:
            t_meas.append(t1 - t0)
            t_ctrl.append(t2 - t1)
    return _stats(t_ctrl), _stats(t_meas)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ticks", type=int, default=5000, help="timed ticks per measurement (default 5000)")
    ap.add_argument("--warmup", type=int, default=500, help="untimed ticks first (default 500)")
    ap.add_argument("--controllers", default=",".join(c for c in CONTROLLERS if c != "open_loop"),
                    help="comma-separated controller names")
    args = ap.parse_args(argv)
    spec = hoap1()
    step_med, step_p95 = bench_mj_step(spec, args.ticks, args.warmup)
    print(f"HOAP-1 standing, {args.ticks} ticks after {args.warmup} warm-up ticks")
    print(f"{'what':<24}{'median µs':>11}{'p95 µs':>9}{'/ mj_step':>11}")
    print(f"{'mj_step (bare)':<24}{step_med:>11.1f}{step_p95:>9.1f}{1.0:>11.2f}")
    meas_done = False
    for name in args.controllers.split(","):
        (c_med, c_p95), (m_med, m_p95) = bench_balancer(spec, name, args.ticks, args.warmup)
        if not meas_done:
            print(f"{'measure (sensors)':<24}{m_med:>11.1f}{m_p95:>9.1f}{m_med / step_med:>11.2f}")
            meas_done = True
        print(f"{name:<24}{c_med:>11.1f}{c_p95:>9.1f}{c_med / step_med:>11.2f}")


if __name__ == "__main__":
    main()
