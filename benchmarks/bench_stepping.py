"""Per-tick cost of the stepping layer while a step is planned or taken, against its base.

Issue 21's budget: while a step is planned or taken, the 95th percentile of the control
period's cost is at most 1.25× that of the base controller.  Runs ``--pushes`` standing
episodes (forward and backward pushes of 1.2–1.4× the statue's level, speed limit on, the
suites' estimated sensing) with the stepper, timing its ``step`` call every tick and
recording what it handed its base controller (the measurement and the pattern samples);
then replays a fresh base controller on those same inputs, tick by tick (its state
follows from them), timing its ``step``.  Prints the median and the 95th percentile (µs)
of both over the ticks where the layer was not idle, their ratio, and the same for the
idle ticks (what the layer costs when it only watches).

    python benchmarks/bench_stepping.py [--controller cog_jacobian_damped_step] [--pushes 6]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from balance_env.benchmark.suites import STEP_WORLD
from balance_env.capturability import HOAP1_STATUE_LEVELS
from balance_env.controllers import make_controller
from balance_env.episode import assemble
from balance_env.patterns import named_pattern
from balance_env.pushes import make_push
from balance_env.robot import hoap1


class _Recorded:
    """The stepper, timed tick by tick; it records what it handed its base (the measurement
    and the two pattern samples), so that a fresh copy of the base can be replayed on them."""

    def __init__(self, stepper):
        self.stepper = stepper
        self.ticks: list[tuple[int, bool]] = []  # (ns, stepping)
        self.inputs: list[tuple] = []
        self.first = None
        base = stepper.base
        inner = base.step

        def spy(meas, now, nxt, **kw):
            self.inputs.append((meas, now, nxt, kw))  # copied after the timed call
            return inner(meas, now, nxt, **kw)

        base.step = spy

    def reset(self, meas, sample):
        self.first = (_copy(meas), sample)
        self.stepper.reset(meas, sample)

    def step(self, meas, now, nxt, **kw):
        st = self.stepper
        t0 = time.perf_counter_ns()
        out = st.step(meas, now, nxt, **kw)
        self.ticks.append((time.perf_counter_ns() - t0, st.phase != "idle"))
        m, a, b, k = self.inputs[-1]
        self.inputs[-1] = (_copy(m), a, b, dict(k))
        return out


def _copy(meas):
    return type(meas)(*(np.array(v) if isinstance(v, np.ndarray) else v for v in meas))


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
    for i in range(-1, a.pushes):  # episode -1: a warm-up (Numba compiles on first calls), not counted
        deg = 0.0 if i % 2 == 0 else 180.0
        factor = (1.2, 1.3, 1.4)[(i // 2) % 3]
        push, _ = make_push(spec, pat, 1.5, factor * HOAP1_STATUE_LEVELS[deg], float(np.deg2rad(deg)), "Ns", 0.05)
        rec = _Recorded(make_controller(a.controller, spec))
        ep = assemble(spec, pat, rec, STEP_WORLD, sensor_rng=np.random.default_rng(max(i, 0)), scripted=[push])
        ep.rollout.reset()
        ep.rollout.run(3.5)
        if i < 0:
            continue
        steps += rec.stepper.state.steps
        # the base alone, replayed on the same inputs (its state follows from them: same targets)
        base = make_controller(a.controller.removesuffix("_step"), spec)
        base.reset(*rec.first)
        for (ns, stepping), (m, now, nxt, kw) in zip(rec.ticks, rec.inputs):
            t0 = time.perf_counter_ns()
            base.step(m, now, nxt, **kw)
            nb = time.perf_counter_ns() - t0
            if stepping:
                active_step.append(ns)
                active_base.append(nb)
            else:
                idle.append((ns, nb))
    if not active_step:
        print("no step was taken: nothing to compare")
        return 1
    (ms, ps), (mb, pb) = _stats(active_step), _stats(active_base)
    (mi, pi), (mib, pib) = _stats([x for x, _ in idle]), _stats([y for _, y in idle])
    print(f"{a.controller}: {a.pushes} pushes, {steps} steps; {len(active_step)} ticks while stepping, "
          f"{len(idle)} idle (µs per controller call, one process, this machine)")
    print(f"  {'':40s} {'median':>8s} {'p95':>8s}")
    print(f"  {'stepper, while stepping':40s} {ms:8.1f} {ps:8.1f}")
    print(f"  {'its base alone, same ticks and inputs':40s} {mb:8.1f} {pb:8.1f}")
    print(f"  {'stepper while idle':40s} {mi:8.1f} {pi:8.1f}")
    print(f"  {'its base alone, the idle ticks':40s} {mib:8.1f} {pib:8.1f}")
    print(f"  ratio while stepping: median {ms / mb:.2f}, p95 {ps / pb:.2f}  (issue 21's budget: p95 <= 1.25); "
          f"idle: median {mi / mib:.2f}, p95 {pi / pib:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
