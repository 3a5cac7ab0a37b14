"""Per-tick cost of the stepping layer while a step is planned or taken, against its base.

Issue 21's budget: while a step is planned or taken, the 95th percentile of the control
period's cost is at most 1.25× that of the base controller.  Runs ``--pushes`` standing
episodes (forward and backward pushes of 1.2–1.4× the statue's level, speed limit on, the
suites' estimated sensing) with the stepper; on every tick it times the stepper's
``step`` call and, on the same measurement and pattern samples the stepper handed its
base, a copy of the base controller kept in the base's state (the stepper's own base is
deep-copied before the tick, so the two calls see the same state).  Prints the median
and the 95th percentile (µs) of both over the ticks where the layer was not idle, and
their ratio; the base's ticks while idle as a reference of the plain cost.

    python benchmarks/bench_stepping.py [--controller cog_jacobian_damped_step] [--pushes 6]
"""

from __future__ import annotations

import argparse
import copy
import time

import numpy as np

from balance_env.benchmark.suites import STEP_WORLD
from balance_env.capturability import HOAP1_STATUE_LEVELS
from balance_env.controllers import make_controller
from balance_env.episode import assemble
from balance_env.patterns import named_pattern
from balance_env.pushes import make_push
from balance_env.robot import hoap1


class _Timed:
    """The stepper, timed; beside it, a copy of its base on the samples the stepper gave it."""

    def __init__(self, stepper):
        self.stepper = stepper
        self.active_step, self.active_base, self.idle_step = [], [], []
        self._seen = None
        base = stepper.base
        inner_step = base.step

        def spy(meas, now, nxt, **kw):  # what the stepper hands its base this tick
            self._seen = (meas, now, nxt, kw)
            return inner_step(meas, now, nxt, **kw)

        base.step = spy

    def reset(self, meas, sample):
        self.stepper.reset(meas, sample)

    def step(self, meas, now, nxt, **kw):
        st = self.stepper
        twin = copy.deepcopy(st.base)  # the base's state before this tick
        pc = time.perf_counter_ns
        t0 = pc()
        out = st.step(meas, now, nxt, **kw)
        t1 = pc()
        if st.phase == "idle":
            self.idle_step.append(t1 - t0)
        else:
            m, a, b, k = self._seen
            twin.step = type(twin).step.__get__(twin)
            t2 = pc()
            twin.step(m, a, b, **k)
            t3 = pc()
            self.active_step.append(t1 - t0)
            self.active_base.append(t3 - t2)
        return out


def _stats(ns) -> tuple[float, float]:
    a = np.asarray(ns, dtype=float) / 1e3
    return float(np.median(a)), float(np.percentile(a, 95))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--controller", default="cog_jacobian_damped_step")
    ap.add_argument("--pushes", type=int, default=6)
    a = ap.parse_args(argv)
    spec = hoap1()
    pat = named_pattern(spec, "stand")
    active_step, active_base, idle = [], [], []
    steps = 0
    for i in range(a.pushes):
        deg = 0.0 if i % 2 == 0 else 180.0
        factor = (1.2, 1.3, 1.4)[(i // 2) % 3]
        push, _ = make_push(spec, pat, 1.5, factor * HOAP1_STATUE_LEVELS[deg], float(np.deg2rad(deg)), "Ns", 0.05)
        timed = _Timed(make_controller(a.controller, spec))
        ep = assemble(spec, pat, timed, STEP_WORLD, sensor_rng=np.random.default_rng(i), scripted=[push])
        ep.rollout.reset()
        ep.rollout.run(3.5)
        active_step += timed.active_step
        active_base += timed.active_base
        idle += timed.idle_step
        steps += timed.stepper.state.steps
    if not active_step:
        print("no step was taken: nothing to compare")
        return 1
    (ms, ps), (mb, pb), (mi, pi) = _stats(active_step), _stats(active_base), _stats(idle)
    print(f"{a.controller}: {a.pushes} pushes, {steps} steps; {len(active_step)} ticks while stepping, "
          f"{len(idle)} idle (µs, one process, this machine)")
    print(f"  {'':34s} {'median':>8s} {'p95':>8s}")
    print(f"  {'stepper, while stepping':34s} {ms:8.1f} {ps:8.1f}")
    print(f"  {'its base, same ticks and inputs':34s} {mb:8.1f} {pb:8.1f}")
    print(f"  {'stepper while idle (= base + ξ)':34s} {mi:8.1f} {pi:8.1f}")
    print(f"  ratio stepping / base: median {ms / mb:.2f}, p95 {ps / pb:.2f}  (issue 21's budget: p95 <= 1.25)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
