"""Environment throughput: env steps per second and real-time factor per action mode.

Runs ``HOAP1Stand-v0`` (default kwargs except ``pushes``) with a zero action in every
action mode on one process/core, then Gymnasium's ``Humanoid-v5`` with random actions
for reference, in the same run.  The real-time factor is simulated seconds per wall
second.

    python benchmarks/bench_env.py [--steps 1000] [--pushes]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from balance_env.env import ACTION_MODES


def _time_env(env, steps: int, action_fn) -> float:
    env.reset(seed=0)
    for _ in range(20):  # warm-up
        env.step(action_fn())
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(action_fn())
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=1000, help="timed env steps per mode (default 1000)")
    ap.add_argument("--pushes", action="store_true", help="keep the registered random pushes")
    ap.add_argument("--env", default="balance_env/HOAP1Stand-v0", help="env id (default the standing env)")
    args = ap.parse_args(argv)
    kwargs = {} if args.pushes else {"pushes": None}
    print(f"{args.env}, {args.steps} steps per mode, zero action, one process")
    print(f"{'env / action mode':<36}{'steps/s':>10}{'× real time':>13}")
    for mode in ACTION_MODES:
        env = gym.make(args.env, action_mode=mode, **kwargs)
        zero = np.zeros(env.action_space.shape, np.float32)
        sps = _time_env(env, args.steps, lambda z=zero: z)
        dt = env.unwrapped.control_period
        print(f"{mode:<36}{sps:>10.0f}{sps * dt:>13.1f}")
        env.close()
    try:
        env = gym.make("Humanoid-v5")
        rng = np.random.default_rng(0)
        space = env.action_space
        sps = _time_env(env, args.steps, lambda: rng.uniform(space.low, space.high).astype(np.float32))
        dt = env.unwrapped.dt
        print(f"{'Humanoid-v5 (reference, random actions)':<36}{sps:>10.0f}{sps * dt:>13.1f}")
    except Exception as exc:  # gymnasium's MuJoCo extra missing
        print(f"Humanoid-v5 unavailable: {exc}")


if __name__ == "__main__":
    main()
