"""Learning curves of train.py runs and seed sweeps: the held-out evaluation fall rate
against environment steps, per seed, with the zero-action reference on the same
evaluation episodes.

A run's SB3 CSV log is split in segments when it is resumed (``progress.csv``, then
``progress_resume1.csv``, ...).  A resume continues from the latest checkpoint, which
may be older than the last logged row, so the steps after it are logged twice;
:func:`read_progress` keeps the later segment's rows (the ones the model that goes on
saw) and drops the earlier segment's from the resume step on.

The evaluation (:class:`~balance_env.agents.callbacks.SeededEvalCallback`) reseeds the
eval env with the run's ``seeds.eval_env`` before every evaluation, so each point of a
curve is the same ``eval_episodes`` episodes (the training distribution, seeds disjoint
from training and from the suites').  :func:`zero_action_reference` runs the zero
action on exactly those episodes: for the balancer modes that is the balancer inside
the env alone (the start of a zero-initialised run), for ``joint_residual`` the open
loop pattern.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import gymnasium as gym
import numpy as np
import yaml

import balance_env  # noqa: F401  (registers the ids)
from balance_env.controllers import controller_config

from .config import ConfigError, RunConfig
from .envs import make_vec_env
from .files import CONFIG_NAME, SWEEP_NAME, find_companion
from .models import get_algo_class

__all__ = ["progress_segments", "read_progress", "eval_curve", "runs_of", "training_budget",
           "zero_action_reference", "policy_evaluation", "curve_rows", "steps_to_fall_rate"]

_SEGMENT = re.compile(r"^progress(?:_resume(\d+))?\.csv$")
_SEED_DIR = re.compile(r"^seed_(\d+)$")


def progress_segments(run: str | Path) -> list[Path]:
    """The run's CSV logs in the order they were written."""
    run = Path(run)
    found = []
    for p in run.glob("progress*.csv"):
        m = _SEGMENT.match(p.name)
        if m:
            found.append((int(m.group(1) or 0), p))
    return [p for _, p in sorted(found)]


def read_progress(run: str | Path) -> dict[str, list[tuple[int, float]]]:
    """Every logged key of the run → ``[(step, value), ...]`` in step order, resumed
    segments merged (see the module's docstring)."""
    merged: dict[str, list[tuple[int, float]]] = {}
    for path in progress_segments(run):
        rows: dict[str, list[tuple[int, float]]] = {}
        first = None
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                step_s = row.get("time/total_timesteps")
                if not step_s:
                    continue
                step = int(float(step_s))
                first = step if first is None else min(first, step)
                for k, v in row.items():
                    if k is None or v in ("", None):
                        continue
                    try:
                        rows.setdefault(k, []).append((step, float(v)))
                    except ValueError:
                        pass
        if first is None:
            continue
        # a resume starts one rollout after its checkpoint: rows of the earlier segments
        # from that rollout on belong to the abandoned continuation
        for k in merged:
            merged[k] = [(s, v) for s, v in merged[k] if s < first]
        for k, pts in rows.items():
            merged.setdefault(k, []).extend(pts)
    return {k: sorted(v) for k, v in merged.items() if v}


def training_budget(run: str | Path) -> dict:
    """What a run cost: ``num_timesteps`` (the last logged step of the merged log),
    ``wall_time_s`` (the sum over its segments of each one's last ``time/time_elapsed``:
    every second spent, the abandoned continuation after a resumed checkpoint included)
    and ``segments`` (how many times it was started)."""
    wall, segments, last = 0.0, 0, None
    for path in progress_segments(run):
        elapsed, step = None, None
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                if row.get("time/time_elapsed"):
                    elapsed = float(row["time/time_elapsed"])
                if row.get("time/total_timesteps"):
                    step = int(float(row["time/total_timesteps"]))
        if step is None:
            continue
        segments += 1
        wall += elapsed or 0.0
        last = step
    return {"num_timesteps": last, "wall_time_s": wall, "segments": segments}


def eval_curve(run: str | Path) -> list[tuple[int, float]]:
    """``[(step, eval fall rate), ...]`` of a run (empty before its first evaluation)."""
    return read_progress(run).get("eval/fall_rate", [])


def runs_of(path: str | Path) -> list[tuple[int, Path]]:
    """``[(seed, run folder), ...]``: the seeds of a sweep folder (``sweep.yml`` and
    ``seed_<k>/``), or the one run a run folder is (its config's seed)."""
    path = Path(path)
    if (path / SWEEP_NAME).is_file():
        out = []
        for d in path.iterdir():
            m = _SEED_DIR.match(d.name)
            if m and d.is_dir() and (d / CONFIG_NAME).is_file():
                out.append((int(m.group(1)), d))
        if not out:
            raise ConfigError(f"sweep folder {path} has no seed_<k>/ run with a {CONFIG_NAME}")
        return sorted(out)
    if (path / CONFIG_NAME).is_file():
        return [(_config(path).seed, path)]
    raise ConfigError(f"{path} is neither a train.py run folder ({CONFIG_NAME}) nor a sweep ({SWEEP_NAME})")


def _config(run: Path) -> RunConfig:
    with open(Path(run) / CONFIG_NAME) as f:
        return RunConfig.from_dict(yaml.safe_load(f), where=str(Path(run) / CONFIG_NAME))


def _eval_setup(run: Path, episodes: int | None) -> tuple[RunConfig, int, int]:
    """The run's config, its evaluation env's seed and the episode count (its own unless
    ``episodes`` is given) that its ``eval/fall_rate`` used."""
    cfg = _config(run)
    seeds = cfg.seeds if "eval_env" in cfg.seeds else cfg.validate().seeds
    n = int(episodes if episodes is not None else cfg.training.eval_episodes)
    if n < 1:
        raise ConfigError(f"episodes must be >= 1, got {n}")
    return cfg, int(seeds["eval_env"]), n


def zero_action_reference(run: str | Path, episodes: int | None = None, controller: str | None = None) -> dict:
    """The zero action on the run's own evaluation episodes (same env, kwargs, seed and
    count as its ``eval/fall_rate``): ``{"fall_rate", "falls", "episodes", "seed",
    "controller"}``.  The zero action needs neither the policy nor the normalisation
    statistics.

    ``controller`` (a name of :data:`balance_env.controllers.CONTROLLERS`) runs that
    controller instead of the run's own on the evaluation env's seed, e.g. the pure
    method on a pure-RL run's evaluation walks.  It is run as the zero action of
    ``residual`` mode (``joint_residual`` for ``open_loop``), which is that controller bit
    for bit; the run's ``action_filter`` is dropped (a zero action is not filtered).

    Which walks: the env draws an episode's world at reset and its push when the push
    comes, from one generator.  Two policies (or controllers) therefore see the same walks
    until one of them ends an episode before its push (a fall with no push, or before
    it); from there on their walks are other draws from the same distribution.  The
    reference is the same walks as the policy's evaluation exactly when neither falls
    before a push."""
    cfg, seed, n = _eval_setup(Path(run), episodes)
    mode, kwargs = cfg.action_mode, dict(cfg.env_kwargs)
    if controller is not None:
        controller_config(controller)  # a clear error naming the known ones
        kwargs["controller"] = controller
        kwargs.pop("action_filter", None)
        if controller == "open_loop":
            mode = "joint_residual"
        elif mode == "joint_residual":
            mode = "residual"
    env = gym.make(cfg.env_id, action_mode=mode, **kwargs)
    controller = env.unwrapped.controller_name
    falls = 0
    try:
        zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
        env.reset(seed=seed)
        for i in range(n):
            if i:
                env.reset()
            done, info = False, {}
            while not done:
                _, _, term, trunc, info = env.step(zero)
                done = term or trunc
            falls += bool(info.get("fallen", False))
    finally:
        env.close()
    return {"fall_rate": falls / n, "falls": falls, "episodes": n, "seed": seed, "controller": controller}


#: env options that do not change what a named controller's zero action does
_INERT_FOR_A_CONTROLLER = ("controller", "action_filter", "gain_range", "weight_range", "residual_scale",
                           "joint_residual_scale", "joint_offset_scale", "observation_extras")


def reference_key(run: str | Path, controller: str, episodes: int | None = None) -> str:
    """What ``zero_action_reference(run, episodes, controller=controller)`` depends on (env
    id, the env options that matter to a named controller, eval seed and episode count), as
    a string: runs with equal keys give the same reference, e.g. the same seed of two
    configurations trained on the same worlds."""
    cfg, seed, n = _eval_setup(Path(run), episodes)
    kwargs = {k: v for k, v in cfg.env_kwargs.items() if k not in _INERT_FOR_A_CONTROLLER}
    return json.dumps([controller, cfg.env_id, kwargs, seed, n], sort_keys=True, default=str)


def policy_evaluation(run: str | Path, model: str | Path = "final_model.zip",
                      vecnormalize: str | Path | None = None, episodes: int | None = None) -> dict:
    """A saved model of the run (``final_model.zip``, or a checkpoint) on the run's own
    evaluation episodes, exactly as training's evaluation runs it (one-env DummyVecEnv,
    reseeded with ``seeds.eval_env``, the saved VecNormalize statistics frozen, the
    deterministic action): ``{"fall_rate", "falls", "episodes", "seed", "rewards" (per
    episode, as ``evaluations.npz`` logs them), "model", "num_timesteps"}``.
    ``vecnormalize`` defaults to the file saved with ``model`` (``vecnormalize.pkl``
    beside the final model, ``rl_model_vecnormalize_<N>_steps.pkl`` beside a checkpoint).
    A checkpoint gives exactly the evaluation logged at its step.  The final model is one
    update later than the last logged evaluation (SB3 evaluates during a rollout, before
    the update that ends it), so its evaluation is the run's true final point."""
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecNormalize

    run = Path(run)
    cfg, seed, n = _eval_setup(run, episodes)
    model_path = Path(model) if Path(model).is_absolute() or Path(model).exists() else run / model
    if not model_path.is_file():
        raise ConfigError(f"no model {model_path}; expected final_model.zip or checkpoints/rl_model_<N>_steps.zip")
    norm = cfg.normalize()
    if vecnormalize is None and norm is not None:
        vecnormalize, tried = find_companion(model_path, "vecnormalize")
        if vecnormalize is None:
            raise ConfigError(f"no VecNormalize statistics for {model_path}; tried {', '.join(map(str, tried))}")
    env = make_vec_env(cfg.env_id, cfg.action_mode, cfg.env_kwargs, 1, subproc=False)
    try:
        if norm is not None:
            env = VecNormalize.load(str(vecnormalize), env)
            env.training, env.norm_reward = False, False
        agent = get_algo_class(cfg.algo).load(str(model_path), device="cpu")
        falls = []

        def _on_step(locals_: dict, globals_: dict) -> None:
            if locals_["done"]:
                falls.append(bool(locals_["info"].get("fallen", False)))

        env.seed(seed)
        rewards, _ = evaluate_policy(agent, env, n_eval_episodes=n, deterministic=True, callback=_on_step,
                                     warn=False, return_episode_rewards=True)
    finally:
        env.close()
    return {"fall_rate": sum(falls) / n, "falls": int(sum(falls)), "episodes": n, "seed": seed,
            "rewards": [float(r) for r in rewards], "model": str(model_path),
            "num_timesteps": int(agent.num_timesteps)}


def curve_rows(path: str | Path, label: str | None = None) -> list[dict]:
    """Long-format rows ``{config, seed, step, eval_fall_rate}`` of a run or sweep."""
    label = label or Path(path).name
    return [{"config": label, "seed": seed, "step": step, "eval_fall_rate": rate}
            for seed, run in runs_of(path) for step, rate in eval_curve(run)]


def steps_to_fall_rate(curve: list[tuple[int, float]], level: float) -> int | None:
    """The first step at which the curve is at or below ``level`` (None if never).  Rates
    are fractions k/n that SB3 logs as ``1 - success rate`` (0.05 arrives as
    0.050000000000000044), so "at" is within 1e-9."""
    for step, rate in curve:
        if rate <= level + 1e-9:
            return step
    return None
