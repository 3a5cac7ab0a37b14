#!/usr/bin/env python
"""Train PPO or SAC (stable-baselines3) on a balance_env id.

The agent acts on the COG-Jacobian balancer through the env's action mode (gains,
weights, gains_weights, residual) or replaces it (joint_residual).  Hyperparameters come
from agents/hyperparams/<algo>.yml, entry "<env id>-<action mode>"; everything used is
written to RUN/config.yml, so a run is rerun with ``--config RUN/config.yml`` and
continued with ``--resume RUN/checkpoints/rl_model_<N>_steps.zip`` (or RUN/final_model.zip).

Examples:
  python train.py --algo ppo --action-mode residual
  python train.py --algo sac --action-mode gains --n-envs 4 --timesteps 200000 --out runs/sac_gains
  python train.py --algo ppo --action-mode weights --hyperparams n_steps=256 "policy_kwargs={net_arch: [64, 64]}"
  python train.py --algo ppo --env-kwargs '{"episode_duration": 0.5}' --timesteps 2048 --config-only
  python train.py --config runs/sac_gains/config.yml --out runs/sac_gains_rerun
  python train.py --resume runs/sac_gains/checkpoints/rl_model_100000_steps.zip

Seeds: training env i of --seed s is seeded 1_000_000 + s*1000 + i, the held-out
evaluation env 10_000_000 + s*1000 (reseeded before every evaluation); the benchmark's
suites use seeds < 1_000_000.  See the agents package docstring for the run folder.

Ctrl-C (or SIGTERM) saves RUN/final_model.zip and RUN/vecnormalize.pkl before exiting
(status "interrupted" in RUN/result.yml, exit code 130).
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")  # before numpy: the balancer's tiny BLAS calls are slower threaded

import argparse  # noqa: E402
import copy  # noqa: E402
import dataclasses  # noqa: E402
import datetime  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import shlex  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import yaml  # noqa: E402

from agents import common  # noqa: E402

STAND_ID = "balance_env/HOAP1Stand-v0"
ACTION_MODES = ("gains", "weights", "gains_weights", "residual", "joint_residual")
TRAINING_DEFAULTS: dict[str, Any] = {
    "eval_freq": 25_000, "eval_episodes": 5, "checkpoint_freq": 100_000, "device": "cpu", "torch_threads": 1,
    "tensorboard_log": None,
}
CONFIG_NAME = "config.yml"


class ConfigError(ValueError):
    """A bad command line or config; reported as ``train.py: error: ...``."""


# ---------------------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py", description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_argument_group("what to train")
    g.add_argument("--algo", choices=common.ALGO_NAMES, default=None, help="algorithm (default: ppo)")
    g.add_argument("--env", default=None, metavar="ID", help=f"Gymnasium env id (default: {STAND_ID})")
    g.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                   help="BalanceEnv action mode (default: residual)")
    g.add_argument("--seed", type=int, default=None,
                   help=f"run seed s, 0..{common.MAX_SEED} (default 0): model generators seeded s, training envs "
                        f"1_000_000 + s*1000 + rank, eval env 10_000_000 + s*1000")
    g.add_argument("--timesteps", type=int, default=None, metavar="N",
                   help="total env steps of the run (overrides the YAML's n_timesteps; with --resume: the total "
                        "to reach, counting the steps already done)")
    g.add_argument("--n-envs", type=int, default=None, metavar="N",
                   help="parallel training envs (SubprocVecEnv when > 1, DummyVecEnv when 1; default: YAML)")
    g.add_argument("--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
                   help="override YAML entries; values are YAML (e.g. n_steps=256 'policy_kwargs={net_arch: [64]}'); "
                        "policy_kwargs / env_kwargs dicts are merged into the YAML's")
    g.add_argument("--env-kwargs", default=None, metavar="JSON",
                   help="extra BalanceEnv keyword arguments as a JSON object, merged over the YAML's env_kwargs "
                        "(e.g. '{\"episode_duration\": 0.5, \"world\": {\"com_noise\": 0.001}}')")
    g.add_argument("--hyperparams-file", default=None, metavar="YAML",
                   help="read the entry from this file instead of agents/hyperparams/<algo>.yml")
    g = p.add_argument_group("evaluation, logging, saving")
    g.add_argument("--eval-freq", type=int, default=None, metavar="N",
                   help=f"evaluate every N env steps on the held-out eval env, 0 = never "
                        f"(default {TRAINING_DEFAULTS['eval_freq']}); logs eval/fall_rate, saves RUN/best_model.zip")
    g.add_argument("--eval-episodes", type=int, default=None, metavar="K",
                   help=f"episodes per evaluation (default {TRAINING_DEFAULTS['eval_episodes']})")
    g.add_argument("--checkpoint-freq", type=int, default=None, metavar="N",
                   help=f"checkpoint every N env steps into RUN/checkpoints (model + VecNormalize stats), 0 = never "
                        f"(default {TRAINING_DEFAULTS['checkpoint_freq']})")
    g.add_argument("--tensorboard-log", default=None, metavar="DIR",
                   help="write TensorBoard events to DIR/<run name> (default: RUN/tensorboard)")
    g.add_argument("--out", default=None, metavar="RUN",
                   help="run folder (default: runs/<algo>_<env>_<mode>_s<seed>_<time>; with --resume: the "
                        "checkpoint's run folder)")
    g.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="tqdm progress bar (default: when stderr is a terminal)")
    g.add_argument("--verbose", type=int, choices=(0, 1), default=1, help="1: SB3's log tables on stdout")
    g = p.add_argument_group("runs")
    g.add_argument("--config", default=None, metavar="RUN/config.yml",
                   help="rerun a saved config exactly (options given explicitly still override it)")
    g.add_argument("--resume", default=None, metavar="CHECKPOINT.zip",
                   help="continue a run from a checkpoint (or final/best model) in its run folder: step counter, "
                        "optimiser state and VecNormalize statistics continue (SAC: replay buffer if saved)")
    g.add_argument("--config-only", action="store_true",
                   help="print the resolved config (YAML) and exit without training")
    g.add_argument("--force", action="store_true", help="allow --out to be a folder that already holds a run")
    g.add_argument("--device", default=None, help="torch device (default cpu: the MLPs are small)")
    g.add_argument("--torch-threads", type=int, default=None, metavar="N", help="torch intra-op threads (default 1)")
    return p


# ---------------------------------------------------------------------------------- config
def _versions() -> dict:
    import gymnasium
    import mujoco
    import numpy
    import stable_baselines3
    import torch

    import balance_env

    return {"python": platform.python_version(), "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "gymnasium": gymnasium.__version__, "numpy": numpy.__version__,
            "mujoco": mujoco.__version__, "balance_env": balance_env.__version__}


def _env_spec(env_id: str) -> dict:
    import gymnasium as gym

    import balance_env  # noqa: F401

    try:
        spec = gym.spec(env_id)
    except Exception as exc:
        raise ConfigError(f"unknown env id {env_id!r}: {exc}") from exc
    return {"kwargs": copy.deepcopy(spec.kwargs), "max_episode_steps": spec.max_episode_steps}


def _parse_env_kwargs(text: str | None) -> dict:
    if text is None:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(f"--env-kwargs is not valid JSON ({exc}): {text!r}") from exc
    if not isinstance(value, dict):
        raise ConfigError(f"--env-kwargs must be a JSON object, got {text!r}")
    if "action_mode" in value:
        raise ConfigError("set the action mode with --action-mode, not in --env-kwargs")
    return value


def hp_of(cfg: dict) -> dict:
    """The flat hyperparameter entry of a config (as in the YAML)."""
    return {**cfg["hyperparams"], "n_timesteps": cfg["n_timesteps"], "n_envs": cfg["n_envs"],
            "env_kwargs": cfg["env_kwargs"]}


def _apply_hp_overrides(cfg: dict, overrides: dict) -> None:
    top = {k: overrides.pop(k) for k in ("n_timesteps", "n_envs", "env_kwargs") if k in overrides}
    if "n_timesteps" in top:
        cfg["n_timesteps"] = top["n_timesteps"]
    if "n_envs" in top:
        cfg["n_envs"] = top["n_envs"]
    if "env_kwargs" in top:
        cfg["env_kwargs"] = {**cfg["env_kwargs"], **(top["env_kwargs"] or {})}
    cfg["hyperparams"] = common.apply_overrides(cfg["hyperparams"], overrides)


def _apply_common_overrides(cfg: dict, args) -> None:
    if args.timesteps is not None:
        cfg["n_timesteps"] = args.timesteps
    if args.n_envs is not None:
        cfg["n_envs"] = args.n_envs
    tr = cfg["training"]
    for key in ("eval_freq", "eval_episodes", "checkpoint_freq", "device", "torch_threads", "tensorboard_log"):
        v = getattr(args, key)
        if v is not None:
            tr[key] = str(Path(v).resolve()) if key == "tensorboard_log" else v


def _seeds(cfg: dict) -> dict:
    s, r0, n = cfg["seed"], cfg["seeds"].get("first_rank", 0), cfg["n_envs"]
    if r0 + n > common.SEED_STRIDE:
        raise ConfigError(f"too many env ranks for seed {s} ({r0 + n} > {common.SEED_STRIDE}); start a new run")
    return {"model": s, "first_rank": r0, "train_envs": [common.train_env_seed(s, r0 + i) for i in range(n)],
            "eval_env": common.eval_env_seed(s)}


def validate(cfg: dict) -> dict:
    if cfg["algo"] not in common.ALGO_NAMES:
        raise ConfigError(f"unknown algo {cfg['algo']!r}; expected one of: {', '.join(common.ALGO_NAMES)}")
    if cfg["action_mode"] not in ACTION_MODES:
        raise ConfigError(f"unknown action mode {cfg['action_mode']!r}; allowed: {', '.join(ACTION_MODES)}")
    try:
        common.train_env_seed(cfg["seed"], 0)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    for key, lo in (("n_timesteps", 1), ("n_envs", 1)):
        v = cfg[key]
        if not isinstance(v, int) or isinstance(v, bool) or v < lo:
            raise ConfigError(f"{key} must be an integer >= {lo}, got {v!r}")
    tr = cfg["training"]
    for key, lo in (("eval_freq", 0), ("eval_episodes", 1), ("checkpoint_freq", 0), ("torch_threads", 1)):
        v = tr[key]
        if not isinstance(v, int) or v < lo:
            raise ConfigError(f"{key.replace('_', '-')} must be an integer >= {lo}, got {v!r}")
    if not isinstance(cfg["env_kwargs"], dict):
        raise ConfigError(f"env_kwargs must be a mapping, got {cfg['env_kwargs']!r}")
    try:
        common.normalize_kwargs(cfg["hyperparams"])
        common.algo_kwargs(cfg["algo"], cfg["hyperparams"])
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    cfg["seeds"] = _seeds(cfg)
    return cfg


def _command(argv: list[str]) -> str:
    return shlex.join(["train.py", *argv])


def config_new(args, argv) -> dict:
    algo = args.algo or "ppo"
    env_id = args.env or STAND_ID
    mode = args.action_mode or "residual"
    seed = 0 if args.seed is None else args.seed
    try:
        hp = common.load_hyperparams(algo, env_id, mode, args.hyperparams_file)
    except (KeyError, OSError) as exc:
        raise ConfigError(str(exc).strip('"')) from exc
    hp_file = str(Path(args.hyperparams_file).resolve()) if args.hyperparams_file else \
        str((common.HYPERPARAMS_DIR / f"{algo}.yml").relative_to(Path(__file__).resolve().parent))
    cfg = {
        "algo": algo, "env_id": env_id, "action_mode": mode, "seed": seed,
        "n_timesteps": hp.pop("n_timesteps"), "n_envs": hp.pop("n_envs"), "env_kwargs": hp.pop("env_kwargs") or {},
        "hyperparams": hp, "training": dict(TRAINING_DEFAULTS), "seeds": {"first_rank": 0},
        "source": {"hyperparams_file": hp_file, "key": common.hyperparams_key(env_id, mode)},
    }
    overrides = _cli_hp(args)
    _apply_hp_overrides(cfg, overrides)
    cfg["env_kwargs"] = {**cfg["env_kwargs"], **_parse_env_kwargs(args.env_kwargs)}
    _apply_common_overrides(cfg, args)
    return _finish(cfg, argv)


def _cli_hp(args) -> dict:
    try:
        return common.parse_key_values(args.hyperparams)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc


def _effective(cfg: dict) -> dict:
    """Every constructor argument of the algorithm as this SB3 version will use it (the YAML's values
    over SB3's defaults); informational: reruns read ``hyperparams``."""
    import inspect

    cls = common.get_algo_class(cfg["algo"])
    skip = {"self", "policy", "env", "verbose", "device", "seed", "tensorboard_log", "_init_setup_model", "kwargs"}
    eff = {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items()
           if k not in skip and p.default is not inspect.Parameter.empty}
    given = {k: v for k, v in cfg["hyperparams"].items() if k not in common.RUN_KEYS and k != "policy"}
    return common.to_plain({**eff, **given})


def _finish(cfg: dict, argv) -> dict:
    cfg["effective_hyperparams"] = _effective(cfg)
    cfg["env_spec"] = _env_spec(cfg["env_id"])
    cfg["versions"] = _versions()
    cfg["command"] = _command(argv)
    cfg["argv"] = list(argv)
    cfg["created"] = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    cfg.setdefault("resumed", [])
    return validate(cfg)


def read_config(path: str | Path) -> dict:
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        with open(path) as f:
            cfg = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}") from exc
    need = ("algo", "env_id", "action_mode", "seed", "n_timesteps", "n_envs", "env_kwargs", "hyperparams")
    if not isinstance(cfg, dict) or any(k not in cfg for k in need):
        raise ConfigError(f"{path} is not a train.py config (needs {', '.join(need)})")
    cfg.setdefault("training", dict(TRAINING_DEFAULTS))
    for k, v in TRAINING_DEFAULTS.items():
        cfg["training"].setdefault(k, v)
    cfg.setdefault("seeds", {"first_rank": 0})
    return cfg


def _check_same(cfg: dict, args, what: str) -> None:
    for opt, key in (("algo", "algo"), ("env", "env_id"), ("action_mode", "action_mode")):
        v = getattr(args, opt)
        if v is not None and v != cfg[key]:
            raise ConfigError(f"--{opt.replace('_', '-')} {v} conflicts with the {what} ({key}: {cfg[key]})")


def config_rerun(args, argv) -> dict:
    old = read_config(args.config)
    _check_same(old, args, f"config {args.config}")
    cfg = {k: copy.deepcopy(old[k]) for k in ("algo", "env_id", "action_mode", "seed", "n_timesteps", "n_envs",
                                              "env_kwargs", "hyperparams", "training")}
    cfg["seeds"] = {"first_rank": 0}
    cfg["source"] = {"config": str(Path(args.config).resolve()), "of": old.get("source")}
    if args.seed is not None:
        cfg["seed"] = args.seed
    _apply_hp_overrides(cfg, _cli_hp(args))
    cfg["env_kwargs"] = {**cfg["env_kwargs"], **_parse_env_kwargs(args.env_kwargs)}
    _apply_common_overrides(cfg, args)
    if old.get("env_spec") and old["env_spec"] != to_plain_spec(_env_spec(cfg["env_id"])):
        warnings.warn(f"the registration of {cfg['env_id']} changed since {args.config} was written "
                      f"(then {old['env_spec']}); the rerun uses the current one", stacklevel=2)
    return _finish(cfg, argv)


def to_plain_spec(spec: dict) -> dict:
    return yaml.safe_load(common.dump_yaml(spec))


def config_resume(args, argv) -> tuple[dict, Path]:
    ckpt = Path(args.resume)
    if not ckpt.is_file():
        raise ConfigError(f"checkpoint not found: {ckpt}")
    cfg_path = common.find_run_config(ckpt)
    if cfg_path is None:
        raise ConfigError(f"no {CONFIG_NAME} in {ckpt.resolve().parent} or its parent: --resume needs a checkpoint "
                          f"inside a run folder written by train.py")
    cfg = read_config(cfg_path)
    _check_same(cfg, args, f"run being resumed ({cfg_path})")
    for opt in ("seed", "hyperparams", "env_kwargs", "hyperparams_file", "config"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt.replace('_', '-')} cannot be combined with --resume (the run's "
                              f"{CONFIG_NAME} fixes it); start a new run instead")
    done = checkpoint_timesteps(ckpt, cfg["algo"])
    prev = {"n_timesteps": cfg["n_timesteps"], "n_envs": cfg["n_envs"],
            "first_rank": cfg["seeds"].get("first_rank", 0)}
    cfg["seeds"] = {"first_rank": prev["first_rank"] + prev["n_envs"]}  # fresh env ranks, same seed block
    _apply_common_overrides(cfg, args)
    if cfg["n_timesteps"] <= done:
        raise ConfigError(f"{ckpt} has already done {done} steps >= the run's total {cfg['n_timesteps']}; "
                          f"pass a larger --timesteps (the total to reach)")
    cfg.setdefault("resumed", []).append({
        "from": str(ckpt.resolve()), "at_timesteps": done, "command": _command(argv), "previous": prev,
        "time": datetime.datetime.now().astimezone().isoformat(timespec="seconds")})
    cfg["versions"] = _versions()
    return validate(cfg), cfg_path.parent


def checkpoint_timesteps(path: Path, algo: str) -> int:
    """The step counter saved in an SB3 zip (read without building the model)."""
    import zipfile

    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
        return int(data["num_timesteps"])
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError, OSError) as exc:
        raise ConfigError(f"{path} is not a valid SB3 {algo.upper()} model ({type(exc).__name__}: {exc})") from exc


def default_out(cfg: dict) -> Path:
    env = cfg["env_id"].split("/")[-1].lower().replace("hoap1", "").split("-v")[0]
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{cfg['algo']}_{env}_{cfg['action_mode']}_s{cfg['seed']}_{stamp}"


# ---------------------------------------------------------------------------------- session
@dataclasses.dataclass
class Session:
    cfg: dict
    out: Path
    model: Any
    venv: Any
    eval_env: Any
    callbacks: list
    resume: Path | None
    start_timesteps: int
    log_interval: int
    progress: Any = None
    notes: list = dataclasses.field(default_factory=list)

    def close(self):
        for env in (self.venv, self.eval_env):
            if env is not None:
                try:
                    env.close()
                except Exception:  # workers already gone after a Ctrl-C
                    pass


def prepare(cfg: dict, out: str | Path, resume: str | Path | None = None, progress: bool = False,
            verbose: int = 0) -> Session:
    """Build envs, normalisation, model (new, or loaded from ``resume``), logger and
    callbacks for ``cfg``; nothing is trained or saved yet."""
    import torch
    from stable_baselines3.common.callbacks import CheckpointCallback
    from stable_baselines3.common.logger import Logger, make_output_format
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.callbacks import FallRateEvalCallback, RolloutStatsCallback, SaveBestCallback, TqdmCallback

    common.limit_threads(1)
    tr = cfg["training"]
    torch.set_num_threads(int(tr["torch_threads"]))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    algo, hp, seed, n_envs = cfg["algo"], hp_of(cfg), cfg["seed"], cfg["n_envs"]
    segment = len(cfg.get("resumed", [])) if resume is not None else 0
    tag = f"_resume{segment}" if segment else ""
    norm = common.normalize_kwargs(hp)
    notes = []

    venv = common.make_vec_env(cfg["env_id"], cfg["action_mode"], cfg["env_kwargs"], n_envs,
                               monitor_dir=out / "monitor", prefix=f"train{tag}")
    venv.seed(cfg["seeds"]["train_envs"][0])
    eval_env = None
    try:
        if resume is not None:
            resume = Path(resume)
            if norm is not None:
                pkl, tried = common.find_companion(resume, "vecnormalize")
                if pkl is None:
                    raise ConfigError(f"no VecNormalize statistics for {resume}; tried "
                                      f"{', '.join(str(c) for c in tried)}")
                try:
                    venv = VecNormalize.load(str(pkl), venv)
                except Exception as exc:
                    raise ConfigError(f"{pkl} is not a valid VecNormalize statistics file ({exc})") from exc
                venv.training = True
                venv.norm_reward = bool(norm["norm_reward"])
                notes.append(f"VecNormalize statistics from {pkl}")
            cls = common.get_algo_class(algo)
            try:
                model = cls.load(resume, env=venv, device=tr["device"], print_system_info=False)
            except Exception as exc:
                raise ConfigError(f"{resume} is not a valid SB3 {algo.upper()} model "
                                  f"({type(exc).__name__}: {exc})") from exc
            if algo == "sac":
                rb, tried = common.find_companion(resume, "replay_buffer")
                if rb is not None:
                    model.load_replay_buffer(rb)
                    notes.append(f"replay buffer from {rb}")
                else:
                    model.learning_starts = model.num_timesteps + int(hp.get("learning_starts", 100))
                    model.random_warmup = False
                    notes.append(f"no replay buffer saved (tried {', '.join(str(c) for c in tried)}): refilling "
                                 f"{hp.get('learning_starts', 100)} transitions with the current policy first")
        else:
            if norm is not None:
                venv = VecNormalize(venv, gamma=float(hp.get("gamma", 0.99)), **norm)
            model = common.build_model(algo, venv, hp, seed=seed, device=tr["device"], verbose=verbose)

        logger_formats = [make_output_format("csv", str(out), tag)]
        if verbose:
            logger_formats.insert(0, make_output_format("stdout", str(out)))
        tb_dir = out / "tensorboard" if not tr["tensorboard_log"] else Path(tr["tensorboard_log"]) / out.name
        logger_formats.append(make_output_format("tensorboard", str(tb_dir)))
        model.set_logger(Logger(folder=str(out), output_formats=logger_formats))

        callbacks: list = [RolloutStatsCallback()]
        if tr["checkpoint_freq"] > 0:
            callbacks.append(CheckpointCallback(
                save_freq=max(tr["checkpoint_freq"] // n_envs, 1), save_path=str(out / "checkpoints"),
                name_prefix="rl_model", save_vecnormalize=True,
                save_replay_buffer=bool(hp.get("save_replay_buffer", False))))
        if tr["eval_freq"] > 0:
            eval_env = common.make_vec_env(cfg["env_id"], cfg["action_mode"], cfg["env_kwargs"], 1, subproc=False)
            if norm is not None:
                eval_env = VecNormalize(eval_env, training=False, norm_obs=norm["norm_obs"], norm_reward=False,
                                        clip_obs=norm.get("clip_obs", 10.0))
            eval_cb = FallRateEvalCallback(
                eval_env, eval_seed=cfg["seeds"]["eval_env"], n_eval_episodes=tr["eval_episodes"],
                eval_freq=max(tr["eval_freq"] // n_envs, 1), log_path=str(out / f"eval{tag}") if tag else str(out),
                best_model_save_path=None, deterministic=True, callback_on_new_best=SaveBestCallback(out),
                verbose=verbose)
            best = out / "best_model.yml"
            if resume is not None and best.is_file():
                with open(best) as f:
                    eval_cb.best_mean_reward = float((yaml.safe_load(f) or {}).get("mean_reward", float("-inf")))
            callbacks.append(eval_cb)
        bar = None
        if progress:
            bar = TqdmCallback(cfg["n_timesteps"])
            callbacks.append(bar)
    except BaseException:
        for env in (venv, eval_env):
            if env is not None:
                env.close()
        raise
    return Session(cfg=cfg, out=out, model=model, venv=venv, eval_env=eval_env, callbacks=callbacks,
                   resume=resume, start_timesteps=int(model.num_timesteps),
                   log_interval=1 if algo == "ppo" else 4, progress=bar, notes=notes)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def train(session: Session) -> dict:
    """Train to ``cfg["n_timesteps"]`` total steps; saves final model + statistics (also
    on KeyboardInterrupt) and RUN/result.yml."""
    from stable_baselines3.common.callbacks import CallbackList

    from agents.callbacks import StopOnRequest

    cfg, out, model = session.cfg, session.out, session.model
    remaining = cfg["n_timesteps"] - model.num_timesteps
    if remaining <= 0:
        session.close()
        raise ConfigError(f"the model has already done {model.num_timesteps} steps >= the run's total "
                          f"{cfg['n_timesteps']}; pass a larger --timesteps")
    status, error = "completed", None
    stop = StopOnRequest()

    def request_stop(signum, frame):  # the first Ctrl-C/SIGTERM: stop at the next step, then save
        if stop.requested:  # the second: stop now
            raise KeyboardInterrupt(f"signal {signum}")
        stop.requested = True

    handlers = {}
    if threading.current_thread() is threading.main_thread():
        handlers = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=remaining, callback=CallbackList([*session.callbacks, stop]),
                    log_interval=session.log_interval, reset_num_timesteps=session.resume is None)
        if stop.requested:
            status = "interrupted"
    except KeyboardInterrupt:
        status = "interrupted"
    except BaseException as exc:
        status, error = "error", f"{type(exc).__name__}: {exc}"
        raise
    finally:
        for sig, previous in handlers.items():
            signal.signal(sig, previous)
        wall = time.perf_counter() - t0
        if session.progress is not None:
            session.progress.close()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the save
        try:
            saved = []
            if status != "error":
                saved.append(common.save_model_atomic(model, out / "final_model.zip"))
                vn = model.get_vec_normalize_env()
                if vn is not None:
                    saved.append(common.save_vecnormalize_atomic(vn, out / "vecnormalize.pkl"))
                if cfg["algo"] == "sac" and cfg["hyperparams"].get("save_replay_buffer", False):
                    saved.append(common.save_replay_buffer_atomic(model, out / "replay_buffer.pkl"))
            steps = int(model.num_timesteps) - session.start_timesteps
            result = {"status": status, "error": error, "start_timesteps": session.start_timesteps,
                      "num_timesteps": int(model.num_timesteps), "target_timesteps": cfg["n_timesteps"],
                      "wall_time_s": round(wall, 3), "steps_per_s": round(steps / wall, 2) if wall > 0 else None,
                      "n_envs": cfg["n_envs"], "saved": [p.name for p in saved], "notes": session.notes,
                      "finished": datetime.datetime.now().astimezone().isoformat(timespec="seconds")}
            common.atomic_write_text(out / "result.yml", common.dump_yaml(result))
        finally:
            signal.signal(signal.SIGINT, previous)
            session.close()
    return result


# ---------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if args.config and args.resume:
            raise ConfigError("--config and --resume exclude each other (a resume reads the run's own config)")
        if args.resume:
            cfg, run_dir = config_resume(args, argv)
            out = Path(args.out) if args.out else run_dir
        else:
            cfg = config_rerun(args, argv) if args.config else config_new(args, argv)
            out = Path(args.out) if args.out else default_out(cfg)
            if (out / CONFIG_NAME).exists() and not args.force:
                raise ConfigError(f"{out} already holds a run ({CONFIG_NAME}); choose another --out, pass --force, "
                                  f"or --resume one of its checkpoints")
        if args.config_only:
            sys.stdout.write(common.dump_yaml(cfg))
            return 0
        progress = sys.stderr.isatty() if args.progress is None else args.progress
        # Ctrl-C and SIGTERM end training with a save, even when started from a shell that
        # ignores SIGINT for background jobs
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, _raise_interrupt)
        session = prepare(cfg, out, resume=args.resume, progress=progress, verbose=args.verbose)
    except ConfigError as exc:
        parser.error(str(exc))
    common.atomic_write_text(out / CONFIG_NAME, common.dump_yaml(cfg))
    print(f"run folder: {out}  ({cfg['algo']} {cfg['env_id']} {cfg['action_mode']}, seed {cfg['seed']}, "
          f"{session.start_timesteps} -> {cfg['n_timesteps']} steps, {cfg['n_envs']} env(s))", flush=True)
    for note in session.notes:
        print(f"note: {note}", flush=True)
    try:
        result = train(session)
    except ConfigError as exc:
        parser.error(str(exc))
    print(f"{result['status']}: {result['num_timesteps']} steps, {result['steps_per_s']} steps/s; "
          f"saved {', '.join(result['saved'])} in {out}", flush=True)
    return 130 if result["status"] == "interrupted" else 0


if __name__ == "__main__":
    sys.exit(main())
