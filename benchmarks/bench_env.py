"""Environment throughput: env steps per second and real-time factor per action mode.

Runs the current standing id (``--env``; default ``balance_env.STAND_ID``, kwargs as
registered except ``pushes``) with a zero action in every action mode on one process/core,
then Gymnasium's ``Humanoid-v5`` with random actions for reference, in the same run.  The
real-time factor is simulated seconds per wall
second.  Each figure is timed ``--repeats`` times (``--steps`` env steps each, after a
warm-up); the median is reported with the slowest and fastest repeat, because a shared
machine's timings wander by ±20 % from one second to the next.

    python benchmarks/bench_env.py [--steps 1000] [--repeats 5] [--pushes]
"""

from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np

import balance_env
from balance_env.env import ACTION_MODES


def _time_env(env, steps: int, repeats: int, action_fn) -> list[float]:
    env.reset(seed=0)
    for _ in range(20):  # warm-up (compiled kernels loaded, caches warm)
        env.step(action_fn())
    rates = []
    for _ in range(repeats):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, term, trunc, _ = env.step(action_fn())
            if term or trunc:
                env.reset()
        rates.append(steps / (time.perf_counter() - t0))
    return rates


def _row(name: str, rates: list[float], dt: float) -> str:
    med = statistics.median(rates)
    return f"{name:<40}{med:>9.0f}{med * dt:>8.1f}   {min(rates) * dt:>5.1f} – {max(rates) * dt:<5.1f}"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=1000, help="timed env steps per repeat (default 1000)")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per mode (default 5)")
    ap.add_argument("--pushes", action="store_true", help="keep the registered random pushes")
    ap.add_argument("--env", default=balance_env.STAND_ID, help=f"env id (default {balance_env.STAND_ID})")
    args = ap.parse_args(argv)
    if args.steps < 1 or args.repeats < 1:
        ap.error(f"--steps and --repeats must be positive, got {args.steps} and {args.repeats}")
    kwargs = {} if args.pushes else {"pushes": None}
    print(f"{args.env}, zero action, one process; {args.repeats} × {args.steps} steps per mode")
    print(f"{'env / action mode':<40}{'steps/s':>9}{'× real':>8}   {'(range × real)':<13}")
    for mode in ACTION_MODES:
        env = gym.make(args.env, action_mode=mode, **kwargs)
        zero = np.zeros(env.action_space.shape, np.float32)
        rates = _time_env(env, args.steps, args.repeats, lambda z=zero: z)
        print(_row(mode, rates, env.unwrapped.control_period), flush=True)
        env.close()
    try:
        env = gym.make("Humanoid-v5")
        rng = np.random.default_rng(0)
        space = env.action_space
        rates = _time_env(env, args.steps, args.repeats,
                          lambda: rng.uniform(space.low, space.high).astype(np.float32))
        print(_row("Humanoid-v5 (reference, random actions)", rates, env.unwrapped.dt))
    except Exception as exc:  # gymnasium's MuJoCo extra missing
        print(f"Humanoid-v5 unavailable: {exc}")


if __name__ == "__main__":
    main()
