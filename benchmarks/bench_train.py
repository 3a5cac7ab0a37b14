"""Training throughput: environment steps per wall second of PPO / SAC ``learn()`` on a
balance_env id, side by side with SB3 on Gymnasium's ``Humanoid-v5`` under the same
settings (the reference), and the env's own cost per step.

Each configuration (algorithm, n_envs, DummyVecEnv / SubprocVecEnv, n_steps, batch size,
epochs, torch threads, network) is built as train.py builds it (the project's
hyperparameter entry with the overrides, Monitor-wrapped envs, VecNormalize on the
observations, the zero-initialised start, train.py's rollout-statistics callback), then
``learn()`` runs ``--warmup`` rollouts untimed (workers started, Numba kernels loaded)
and ``--rollouts`` rollouts timed; steps/s = env steps counted by the model / wall time.
The same configuration is then run on ``Humanoid-v5`` (unless ``--no-reference``).  A
shared machine's timings wander: the ratio balance / Humanoid of the same row is the
figure to compare between runs; ``uptime``'s load is printed with the table.

    python benchmarks/bench_train.py                  # the sweep (about 10 min on 2 cores)
    python benchmarks/bench_train.py --quick          # baseline and best guess only (about 2 min)
    python benchmarks/bench_train.py --only fast --env walk --algos ppo
    python benchmarks/bench_train.py --list           # the configurations of the sweep
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # before numpy, as train.py does

import numpy as np  # noqa: E402
from balance_env.agents.envs import limit_threads, make_vec_env  # noqa: E402
from balance_env.agents.hparams import load_hyperparams  # noqa: E402

import balance_env  # noqa: E402

REFERENCE_ID = "Humanoid-v5"
#: ``--env`` names: the current ids and the issue-12 ids (-v1: the model's contact, oracle sensing).
ENV_IDS = {"stand": balance_env.STAND_ID, "walk": balance_env.WALK_ID,
           "stand-v1": getattr(balance_env, "STAND_ID_V1", "balance_env/HOAP1Stand-v1"),
           "walk-v1": getattr(balance_env, "WALK_ID_V1", "balance_env/HOAP1Walk-v1")}
ACTION_MODE = "residual"


@dataclasses.dataclass(frozen=True)
class Setting:
    """One row of the sweep: what differs from the hyperparameter file's entry."""

    name: str
    algo: str = "ppo"
    n_envs: int = 2
    subproc: bool = True
    n_steps: int = 1024          # PPO: steps per env per rollout (rollout = n_steps * n_envs)
    batch_size: int = 256
    n_epochs: int = 10           # PPO epochs per rollout; SAC: gradient_steps per vector step
    threads: int = 1             # torch.set_num_threads in the learner process
    net: tuple = (256, 256)

    @property
    def vec(self) -> str:
        return "subproc" if self.subproc else "dummy"

    def hyperparams(self, entry: dict) -> dict:
        hp = {k: v for k, v in entry.items() if k not in ("n_timesteps", "n_envs", "env_kwargs")}
        pk = dict(hp.get("policy_kwargs") or {})
        hp["batch_size"] = self.batch_size
        if self.algo == "ppo":
            hp["n_steps"], hp["n_epochs"] = self.n_steps, self.n_epochs
            pk["net_arch"] = {"pi": list(self.net), "vf": list(self.net)}
        else:
            hp["gradient_steps"] = self.n_epochs
            pk["net_arch"] = list(self.net)
            hp["learning_starts"] = 0  # updates from the first timed step on
            hp["buffer_size"] = 100_000
        hp["policy_kwargs"] = pk
        return hp

    def describe(self) -> str:
        net = "x".join(map(str, self.net))
        if self.algo == "ppo":
            return (f"{self.n_envs} {self.vec}, n_steps {self.n_steps} (rollout {self.n_steps * self.n_envs}), "
                    f"batch {self.batch_size}, {self.n_epochs} epochs, {self.threads} thread(s), net {net}")
        return (f"{self.n_envs} {self.vec}, batch {self.batch_size}, {self.n_epochs} gradient step(s)/vec step, "
                f"{self.threads} thread(s), net {net}")


def _sweep() -> list[Setting]:
    """The levers, one at a time from today's setting (``baseline``: 2 envs as the bundled
    walk agent was trained, the file's n_steps 512 / batch 256 / 10 epochs / 256x256)."""
    base = Setting("baseline", n_envs=2, n_steps=512)
    r = dataclasses.replace
    return [
        base,
        r(base, name="n_envs=1 dummy", n_envs=1, subproc=False, n_steps=2048),
        r(base, name="n_envs=2 dummy", subproc=False, n_steps=1024),
        r(base, name="n_envs=2 subproc", n_steps=1024),
        r(base, name="n_envs=4 dummy", n_envs=4, subproc=False, n_steps=512),
        r(base, name="n_envs=4 subproc", n_envs=4, n_steps=512),
        r(base, name="n_envs=8 subproc (file)", n_envs=8, n_steps=512),
        r(base, name="n_envs=4 threads=2", n_envs=4, n_steps=512, threads=2),
        r(base, name="n_envs=4 batch=512", n_envs=4, n_steps=512, batch_size=512),
        r(base, name="n_envs=4 epochs=5", n_envs=4, n_steps=512, n_epochs=5),
        r(base, name="n_envs=4 net=64x64", n_envs=4, n_steps=512, net=(64, 64)),
        FAST,
        FAST_SHARED,
        Setting("sac file", algo="sac", n_envs=4, subproc=True, batch_size=256, n_epochs=4),
        Setting("sac 1 grad/step", algo="sac", n_envs=4, subproc=True, batch_size=256, n_epochs=1),
    ]


#: The proposed fast PPO configuration: 4 SubprocVecEnv workers on 2 cores (the policy's
#: forward pass is paid once per 4 env steps), rollout 4 x 1024 = 4096 steps (the file's),
#: 10 epochs of batch 512 (80 gradient steps per rollout), the file's 256x256 networks,
#: one torch thread.
FAST = Setting("fast", n_envs=4, subproc=True, n_steps=1024, batch_size=512, n_epochs=10, threads=1,
               net=(256, 256))


#: The same with the 4 envs in the learner's process (DummyVecEnv): no pipes, the least CPU
#: per step; the faster of the two when other jobs share the cores (train.py --vec-env dummy).
FAST_SHARED = dataclasses.replace(FAST, name="fast, shared cores", subproc=False)


def _quick() -> list[Setting]:
    return [Setting("baseline", n_envs=2, n_steps=512), FAST, FAST_SHARED]


# ---------------------------------------------------------------------------------- env cost
class _Timed:
    """A stand-in for the ``mujoco`` module inside ``balance_env.sim`` that times
    ``mj_step1`` / ``mj_step2`` (the physics) and passes everything else through."""

    def __init__(self, mod):
        self._mod, self.ns = mod, 0

    def __getattr__(self, name):
        return getattr(self._mod, name)

    def mj_step1(self, m, d):
        t0 = time.perf_counter_ns()
        self._mod.mj_step1(m, d)
        self.ns += time.perf_counter_ns() - t0

    def mj_step2(self, m, d):
        t0 = time.perf_counter_ns()
        self._mod.mj_step2(m, d)
        self.ns += time.perf_counter_ns() - t0


def env_cost(env_id: str, steps: int, repeats: int = 3) -> dict:
    """µs per env step (registered kwargs, residual mode, zero action; median of
    ``repeats``) and the physics part (mj_step1 + mj_step2, timed in a separate pass)."""
    import gymnasium as gym

    import balance_env.sim as sim_mod

    env = gym.make(env_id, action_mode=ACTION_MODE)
    zero = np.zeros(env.action_space.shape, np.float32)

    def run(n):
        env.reset(seed=0)
        t0 = time.perf_counter()
        for _ in range(n):
            _, _, term, trunc, _ = env.step(zero)
            if term or trunc:
                env.reset()
        return time.perf_counter() - t0

    run(50)
    us = statistics.median(run(steps) / steps * 1e6 for _ in range(repeats))
    timed = _Timed(sim_mod.mujoco)
    sim_mod.mujoco = timed
    try:
        total = run(steps)
    finally:
        sim_mod.mujoco = timed._mod
    env.close()
    return {"us_per_step": us, "physics_us": timed.ns / 1e3 / steps, "timed_total_us": total / steps * 1e6}


def reference_cost(steps: int, repeats: int = 3) -> float:
    import gymnasium as gym

    env = gym.make(REFERENCE_ID)
    rng = np.random.default_rng(0)
    acts = rng.uniform(env.action_space.low, env.action_space.high, (steps, *env.action_space.shape))
    acts = acts.astype(np.float32)

    def run():
        env.reset(seed=0)
        t0 = time.perf_counter()
        for a in acts:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        return time.perf_counter() - t0

    run()
    us = statistics.median(run() / steps * 1e6 for _ in range(repeats))
    env.close()
    return us


# ---------------------------------------------------------------------------------- training throughput
@dataclasses.dataclass
class _RefFactory:
    """Picklable Humanoid-v5 constructor (Monitor-wrapped, one BLAS thread in a worker)."""

    worker: bool

    def __call__(self):
        import gymnasium as gym
        from stable_baselines3.common.monitor import Monitor

        if self.worker:
            import signal

            signal.signal(signal.SIGINT, signal.SIG_IGN)
            limit_threads(1)
        return Monitor(gym.make(REFERENCE_ID))


def _make_venv(env_id: str | None, s: Setting):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    if env_id is None:
        fns = [_RefFactory(s.subproc) for _ in range(s.n_envs)]
        venv = SubprocVecEnv(fns) if s.subproc else DummyVecEnv(fns)
    else:
        venv = make_vec_env(env_id, ACTION_MODE, {}, s.n_envs, subproc=s.subproc)
    venv.seed(1_000_000)
    return VecNormalize(venv, norm_obs=True, norm_reward=False, gamma=0.99)


def _proc_cpu(pid: int) -> float:
    """CPU seconds (user + system) of process ``pid`` so far (Linux /proc; 0 elsewhere)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError):
        return 0.0


def _cpu_seconds(venv) -> float:
    """CPU seconds so far of this process and of the venv's worker processes."""
    inner = venv
    while hasattr(inner, "venv"):
        inner = inner.venv
    workers = getattr(inner, "processes", ())
    return time.process_time() + sum(_proc_cpu(p.pid) for p in workers)


def _timed_method(fn, spent: dict, name: str):
    def timed(*a, **kw):
        t0 = time.perf_counter()
        try:
            return fn(*a, **kw)
        finally:
            spent[name] += time.perf_counter() - t0

    return timed


def train_rate(env_id: str | None, s: Setting, entry: dict, rollouts: int, warmup: int) -> dict:
    """Env steps per wall second of ``learn()`` and the shares of the wall time spent collecting
    rollouts (env steps, policy forward passes, pipes) and updating (``env_id`` None: the Humanoid-v5 reference)."""
    import torch
    from balance_env.agents.callbacks import RolloutStatsCallback
    from balance_env.agents.models import build_model
    from stable_baselines3.common.logger import Logger

    torch.set_num_threads(s.threads)
    hp = s.hyperparams(entry)
    if env_id is None:
        hp["zero_init"] = False
        hp.pop("callback", None)
    venv = _make_venv(env_id, s)
    try:
        model = build_model(s.algo, venv, hp, seed=0, device="cpu", verbose=0)
        model.set_logger(Logger(folder=None, output_formats=[]))
        # PPO: one rollout + update per n_steps * n_envs; SAC: count vector steps the same way
        chunk = s.n_steps * s.n_envs if s.algo == "ppo" else 256 * s.n_envs
        cb = RolloutStatsCallback()
        model.learn(total_timesteps=warmup * chunk, callback=cb, reset_num_timesteps=True)
        spent = {"collect": 0.0, "update": 0.0}
        for name, attr in (("collect", "collect_rollouts"), ("update", "train")):
            setattr(model, attr, _timed_method(getattr(model, attr), spent, name))
        n0 = model.num_timesteps
        c0 = _cpu_seconds(venv)
        t0 = time.perf_counter()
        model.learn(total_timesteps=rollouts * chunk, callback=cb, reset_num_timesteps=False)
        wall = time.perf_counter() - t0
        steps = model.num_timesteps - n0
        cpu = _cpu_seconds(venv) - c0
        return {"steps_per_s": steps / wall, "wall_s": wall, "cpu_us_per_step": cpu / steps * 1e6,
                "cpu_per_wall": cpu / wall,
                "update_share": spent["update"] / wall, "collect_share": spent["collect"] / wall}
    finally:
        venv.close()


def _load() -> str:
    try:
        return ", ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="baseline and fast only, shorter timing")
    ap.add_argument("--env", default="stand", help="stand, walk, or both (comma-separated)")
    ap.add_argument("--algos", default="ppo,sac", help="comma-separated: ppo, sac")
    ap.add_argument("--only", default=None, help="comma-separated row names of the sweep (see --list)")
    ap.add_argument("--rollouts", type=int, default=None, help="timed rollouts per row (default 3, --quick 2)")
    ap.add_argument("--warmup", type=int, default=1, help="untimed rollouts first (default 1)")
    ap.add_argument("--env-steps", type=int, default=None,
                    help="steps per env-cost repeat (default 2000, --quick 1000)")
    ap.add_argument("--no-reference", action="store_true", help=f"skip {REFERENCE_ID}")
    ap.add_argument("--also", default=None, metavar="ENVS",
                    help="more envs (comma-separated) on which only the baseline and fast rows run; their "
                         f"{REFERENCE_ID} figures are those of the same rows on the first env")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the rows as JSON")
    ap.add_argument("--list", action="store_true", help="print the sweep's rows and exit")
    args = ap.parse_args(argv)
    rows = _quick() if args.quick else _sweep()
    if args.only:
        names = [n.strip() for n in args.only.split(",")]
        known = {r.name: r for r in _sweep() + _quick()}
        bad = [n for n in names if n not in known]
        if bad:
            ap.error(f"unknown row(s) {', '.join(map(repr, bad))}; rows: {', '.join(known)}")
        rows = [known[n] for n in names]
    algos = [a.strip() for a in args.algos.split(",")]
    bad = [a for a in algos if a not in ("ppo", "sac")]
    if bad:
        ap.error(f"unknown algo(s) {', '.join(bad)}; allowed: ppo, sac")
    rows = [r for r in rows if r.algo in algos]
    envs = [e.strip() for e in args.env.split(",")] if args.env != "both" else ["stand", "walk"]
    also = [e.strip() for e in args.also.split(",")] if args.also else []
    bad = [e for e in envs + also if e not in ENV_IDS]
    if bad:
        ap.error(f"unknown env(s) {', '.join(bad)}; allowed: {', '.join(ENV_IDS)}, both")
    if args.list:
        for r in rows:
            print(f"{r.name:<26} {r.algo}: {r.describe()}")
        return 0
    rollouts = args.rollouts if args.rollouts is not None else (2 if args.quick else 3)
    env_steps = args.env_steps if args.env_steps is not None else (1000 if args.quick else 2000)
    if rollouts < 1 or args.warmup < 0 or env_steps < 1:
        ap.error("--rollouts and --env-steps must be >= 1, --warmup >= 0")
    limit_threads(1)

    print(f"# training throughput, {os.cpu_count()} CPU(s); load at start: {_load()}", flush=True)
    print(f"# command: {' '.join(['python', 'benchmarks/bench_train.py', *sys.argv[1:]])}", flush=True)
    costs = {}
    for e in envs + [e for e in also if e not in envs]:
        costs[e] = env_cost(ENV_IDS[e], env_steps)
        c = costs[e]
        print(f"# env cost {ENV_IDS[e]} ({ACTION_MODE}, zero action, registered pushes): "
              f"{c['us_per_step']:.0f} µs/step, of which physics (10 x mj_step1+mj_step2) {c['physics_us']:.0f} µs "
              f"-> at most {1e6 / c['us_per_step']:.0f} steps/s per core", flush=True)
    if not args.no_reference:
        ref_us = reference_cost(env_steps)
        print(f"# env cost {REFERENCE_ID} (random actions): {ref_us:.0f} µs/step", flush=True)

    results = []
    header = "| env | row | algo | setting | steps/s | CPU µs/step | CPUs busy | update share |"
    if not args.no_reference:
        header += f" {REFERENCE_ID} steps/s | {REFERENCE_ID} CPU µs/step | ratio |"
    lines = [header, "|" + "---|" * (header.count("|") - 1)]
    refs: dict = {}
    todo = [(e, r) for e in envs for r in rows]
    todo += [(e, r) for e in also for r in _quick() if r.algo in algos]
    for e, r in todo:
        env_id = ENV_IDS[e]
        entry = load_hyperparams(r.algo, env_id, ACTION_MODE)
        got = train_rate(env_id, r, entry, rollouts, args.warmup)
        if args.no_reference:
            ref = None
        elif r in refs:
            ref = refs[r]
        else:
            ref = refs[r] = train_rate(None, r, entry, rollouts, args.warmup)
        rate = got["steps_per_s"]
        res = {"env": env_id, "row": r.name, **dataclasses.asdict(r), **got, "reference": ref, "load": _load()}
        results.append(res)
        line = (f"| {e} | {r.name} | {r.algo} | {r.describe()} | {rate:.0f} | {got['cpu_us_per_step']:.0f} | "
                f"{got['cpu_per_wall']:.2f} | {got['update_share']:.0%} |")
        if ref is not None:
            line += (f" {ref['steps_per_s']:.0f} | {ref['cpu_us_per_step']:.0f} | "
                     f"{rate / ref['steps_per_s']:.2f} |")
        lines.append(line)
        print(f"# {line}   (load {res['load']})", flush=True)
    print(f"\nload at end: {_load()}")
    for e, c in costs.items():
        print(f"env cost {ENV_IDS[e]}: {c['us_per_step']:.0f} µs/step (physics {c['physics_us']:.0f} µs)")
    if not args.no_reference:
        print(f"env cost {REFERENCE_ID}: {ref_us:.0f} µs/step")
    print()
    print("\n".join(lines))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"env_cost": costs, "rows": results}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
