"""The ``train.py`` / ``balance-train`` command line: PPO or SAC (stable-baselines3) on a
balance_env id.

The agent acts on the COG-Jacobian balancer through the env's action mode (gains,
weights, gains_weights, residual) or replaces it (joint_residual).  Hyperparameters come
from hyperparams/<algo>.yml (entry "<env id>-<action mode>"; for the default mode,
residual, the bare "<env id>" entry that rl-zoo3 reads too); everything used is written
to RUN/config.yml, so a run is rerun with ``--config RUN/config.yml`` and continued with
``--resume RUN/checkpoints/rl_model_<N>_steps.zip`` (or RUN/final_model.zip).  A resume
loads the checkpoint with SB3's full loader (the optimiser state and counters need it),
which unpickles objects stored in the zip: resume only run folders you wrote or trust
(the VecNormalize statistics are read from their ``.npz``, without pickle; see
:mod:`balance_env.agents.experiment`).

Examples:
  balance-train --algo ppo --action-mode residual
  balance-train --algo sac --action-mode gains --n-envs 4 --timesteps 200000 --out runs/sac_gains
  balance-train --algo ppo --action-mode weights --hyperparams n_steps=256 "policy_kwargs={net_arch: [64, 64]}"
  balance-train --algo ppo --env-kwargs '{"episode_duration": 0.5}' --timesteps 2048 --config-only
  balance-train --config runs/sac_gains/config.yml --out runs/sac_gains_rerun
  balance-train --resume runs/sac_gains/checkpoints/rl_model_100000_steps.zip
  balance-train --algo ppo --seeds 0,1,2 --out runs/ppo_sweep                # one run per seed
  balance-train --algo ppo --seeds 0,1,2 --backend ray --out runs/ppo_sweep  # each seed a Ray task
  balance-train --resume runs/ppo_sweep          # skip finished seeds, continue the others
                                                 # (same --backend/--workers as the sweep's)

Seed sweeps (--seeds): seed s trains exactly as --seed s would, into RUN/seed_<s>/; RUN/sweep.yml
lists every seed's run folder, command line and final status.  --backend local runs the seeds
one after the other in this process (--workers N: N at a time, each in its own process);
--backend ray makes each seed a Ray task (ray.init(): --ray-address or RAY_ADDRESS, else a
local Ray with --workers CPUs).

Seeds: training env i of --seed s is seeded 1_000_000 + s*1000 + i, the held-out
evaluation env 10_000_000 + s*1000 (reseeded before every evaluation); the benchmark's
suites use seeds < 1_000_000.  See the balance_env.agents docstring for the run folder.

Ctrl-C (or SIGTERM) saves RUN/final_model.zip and RUN/vecnormalize.pkl before exiting
(status "interrupted" in RUN/result.yml, exit code 130).

One writer per folder: a run holds RUN/.lock (naming its pid) while it writes, a sweep
SWEEP/.lock; a second train.py, --force or --resume on a folder another process writes is
refused, naming that pid, before anything is written.  --timesteps is the total of the
whole run: a resumed run ends at the step where the same run, never stopped, ends (PPO:
the first multiple of n_steps x n_envs at or above it).
"""

from __future__ import annotations

import argparse
import copy
import datetime
import json
import shlex
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import yaml

import balance_env
from balance_env.errors import BalanceEnvLockedError, did_you_mean
from balance_env.fileio import BalanceEnvWriteError
from balance_env.robot import DEFAULT_ROBOT, robot_names

from . import sweep as sweep_mod
from .config import ConfigError, RunConfig, TrainingOptions, version_changes, versions
from .files import CONFIG_NAME, dump_yaml, find_run_config
from .hparams import (
    ACTION_MODES,
    ALGO_NAMES,
    DEFAULT_ACTION_MODE,
    HYPERPARAMS_DIR,
    apply_overrides,
    hyperparams_key,
    load_hyperparams,
    parse_key_values,
)
from .models import effective_hyperparams
from .runs import checkpoint_timesteps, run_training
from .seeds import MAX_SEED, parse_seeds
from .sweep import BACKENDS, SeedTask

__all__ = ["STAND_ID", "build_parser", "config_new", "config_rerun", "config_resume", "read_config",
           "checkpoint_timesteps", "default_out", "seed_task", "run_training", "main"]

STAND_ID = balance_env.STAND_ID  # the current standing id (HOAP1Stand-v1)
_DEFAULTS = TrainingOptions()
_TRAINING_FLAGS = ("eval_freq", "eval_episodes", "checkpoint_freq", "device", "torch_threads", "tensorboard_log",
                   "vec_env")


def _prog_name() -> str:
    """``train.py`` (or the wrapper's name) when run as a script, else the console script's name."""
    name = Path(sys.argv[0]).name if sys.argv and sys.argv[0] else ""
    return name if name.endswith(".py") else "balance-train"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog=_prog_name(), description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 1)[1], formatter_class=argparse.RawDescriptionHelpFormatter)
    g = p.add_argument_group("what to train")
    g.add_argument("--algo", choices=ALGO_NAMES, default=None, help="algorithm (default: ppo)")
    g.add_argument("--env", default=None, metavar="ID", help=f"Gymnasium env id (default: {STAND_ID})")
    g.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                   help=f"BalanceEnv action mode (default: {DEFAULT_ACTION_MODE})")
    g.add_argument("--seed", type=int, default=None,
                   help=f"run seed s, 0..{MAX_SEED} (default 0): model generators seeded s, training envs "
                        f"1_000_000 + s*1000 + rank, eval env 10_000_000 + s*1000")
    g.add_argument("--seeds", default=None, metavar="S1,S2,...",
                   help="a seed sweep: one run per seed (comma-separated, each once), in RUN/seed_<s>/, with the "
                        "manifest RUN/sweep.yml; excludes --seed")
    g.add_argument("--timesteps", type=int, default=None, metavar="N",
                   help="total env steps of the run (overrides the YAML's n_timesteps; with --resume: the total "
                        "to reach, counting the steps already done)")
    g.add_argument("--n-envs", type=int, default=None, metavar="N",
                   help="parallel training envs (default: YAML; run as --vec-env says)")
    g.add_argument("--hyperparams", nargs="+", default=None, metavar="KEY=VALUE",
                   help="override YAML entries; values are YAML (e.g. n_steps=256 'policy_kwargs={net_arch: [64]}'); "
                        "policy_kwargs / env_kwargs dicts are merged into the YAML's")
    g.add_argument("--env-kwargs", default=None, metavar="JSON",
                   help="extra BalanceEnv keyword arguments as a JSON object, merged over the YAML's env_kwargs "
                        "(e.g. '{\"episode_duration\": 0.5, \"world\": {\"com_noise\": 0.001}}')")
    g.add_argument("--robot", default=None, metavar="NAME",
                   help=f"the robot: {', '.join(robot_names())} (default {DEFAULT_ROBOT}); recorded as the run's "
                        "env_kwargs robot")
    g.add_argument("--hyperparams-file", default=None, metavar="YAML",
                   help="read the entry from this file instead of the bundled hyperparams/<algo>.yml")
    g = p.add_argument_group("evaluation, logging, saving")
    g.add_argument("--eval-freq", type=int, default=None, metavar="N",
                   help=f"evaluate every N env steps on the held-out eval env, 0 = never "
                        f"(default {_DEFAULTS.eval_freq}); logs eval/fall_rate, saves RUN/best_model.zip")
    g.add_argument("--eval-episodes", type=int, default=None, metavar="K",
                   help=f"episodes per evaluation (default {_DEFAULTS.eval_episodes})")
    g.add_argument("--checkpoint-freq", type=int, default=None, metavar="N",
                   help=f"checkpoint every N env steps into RUN/checkpoints (model + VecNormalize stats, written "
                        f"atomically), 0 = never (default {_DEFAULTS.checkpoint_freq})")
    g.add_argument("--tensorboard-log", default=None, metavar="DIR",
                   help="write TensorBoard events to DIR/<run name> (default: RUN/tensorboard)")
    g.add_argument("--out", default=None, metavar="RUN",
                   help="run folder (default: runs/<algo>_<env>_<mode>_s<seed>_<time>; with --resume: the "
                        "checkpoint's run folder)")
    g.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                   help="SB3's progress bar (default: when stderr is a terminal)")
    g.add_argument("--verbose", type=int, choices=(0, 1), default=1, help="1: SB3's log tables on stdout")
    g = p.add_argument_group("runs")
    g.add_argument("--config", default=None, metavar="RUN/config.yml",
                   help="rerun a saved config exactly (options given explicitly still override it)")
    g.add_argument("--resume", default=None, metavar="CHECKPOINT.zip|SWEEP",
                   help="continue a run from a checkpoint (or final/best model) in its run folder: step counter, "
                        "optimiser state and VecNormalize statistics continue (SAC: replay buffer if saved); a "
                        "sweep folder (with sweep.yml): skip the finished seeds, continue the others. The "
                        "checkpoint is loaded with SB3's full loader, which unpickles it: resume only your own "
                        "(or trusted) runs")
    g.add_argument("--allow-version-change", action="store_true",
                   help="let --resume continue a run recorded with other versions of mujoco, numpy, numba, "
                        "scipy, torch, SB3 or gymnasium (refused by default: the numbers would mix releases)")
    g.add_argument("--config-only", action="store_true",
                   help="print the resolved config (YAML) and exit without training")
    g.add_argument("--force", action="store_true",
                   help="reuse an --out folder that holds a run: its run files are first moved to "
                        "RUN.replaced-<time>/ (nothing is deleted)")
    g.add_argument("--device", default=None, help="torch device (default cpu: the MLPs are small)")
    g.add_argument("--torch-threads", type=int, default=None, metavar="N", help="torch intra-op threads (default 1)")
    g.add_argument("--vec-env", choices=TrainingOptions.VEC_ENVS, default=None,
                   help="auto (default): SubprocVecEnv when --n-envs > 1, else DummyVecEnv; dummy: every env in "
                        "this process (cheapest per step when the cores are shared); subproc: one process per env. "
                        "Speed only: the same seed gives the same run")
    g = p.add_argument_group("seed sweeps (--seeds, or --resume SWEEP)")
    g.add_argument("--backend", choices=BACKENDS, default=None,
                   help="local (default): the seeds in this process, or --workers at a time in their own processes; "
                        "ray: each seed a Ray task")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local: seeds trained at the same time (default 1: one after the other, in this process); "
                        "ray: CPUs of a Ray started here (default: all)")
    g.add_argument("--ray-address", default=None, metavar="ADDR",
                   help="the Ray cluster to join (default: RAY_ADDRESS, else a local Ray)")
    return p


# ---------------------------------------------------------------------------------- config
def _env_spec(env_id: str) -> dict:
    try:
        spec = gym.spec(env_id)
    except Exception as exc:
        hint = "" if "did you mean" in str(exc).lower() else did_you_mean(env_id, gym.registry)
        raise ConfigError(f"unknown env id {env_id!r}: {exc}{hint}") from exc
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


def _cli_hp(args) -> dict:
    try:
        return parse_key_values(args.hyperparams)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc


def _apply_hp_overrides(cfg: RunConfig, overrides: dict) -> None:
    top = {k: overrides.pop(k) for k in ("n_timesteps", "n_envs", "env_kwargs") if k in overrides}
    if "n_timesteps" in top:
        cfg.n_timesteps = top["n_timesteps"]
    if "n_envs" in top:
        cfg.n_envs = top["n_envs"]
    if "env_kwargs" in top:
        cfg.env_kwargs = {**cfg.env_kwargs, **(top["env_kwargs"] or {})}
    cfg.hyperparams = apply_overrides(cfg.hyperparams, overrides)


def _apply_common_overrides(cfg: RunConfig, args) -> None:
    if args.timesteps is not None:
        cfg.n_timesteps = args.timesteps
    if args.n_envs is not None:
        cfg.n_envs = args.n_envs
    for key in _TRAINING_FLAGS:
        v = getattr(args, key)
        if v is not None:
            setattr(cfg.training, key, str(Path(v).resolve()) if key == "tensorboard_log" else v)


def _apply_robot(cfg: RunConfig, args) -> None:
    """``--robot NAME``: the env's ``robot`` argument (``env_kwargs``)."""
    if args.robot is None:
        return
    names = robot_names()
    if args.robot not in names:
        raise ConfigError(f"unknown robot {args.robot!r}; known: {', '.join(names)}{did_you_mean(args.robot, names)}")
    given = cfg.env_kwargs.get("robot")
    if given is not None and given != args.robot:
        raise ConfigError(f"--robot {args.robot} conflicts with env_kwargs robot: {given}")
    cfg.env_kwargs = {**cfg.env_kwargs, "robot": args.robot}


def _command(argv: list[str]) -> str:
    return shlex.join(["train.py", *argv])


def _now() -> str:
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def _finish(cfg: RunConfig, argv) -> RunConfig:
    cfg.validate()  # unknown hyperparameters fail here, before anything is built
    cfg.effective_hyperparams = effective_hyperparams(cfg.algo, cfg.hyperparams)
    cfg.env_spec = _env_spec(cfg.env_id)
    cfg.versions = versions()
    cfg.command = _command(argv)
    cfg.argv = list(argv)
    cfg.created = _now()
    return cfg.validate()


def config_new(args, argv) -> RunConfig:
    """The config of a new run from the command line."""
    algo = args.algo or "ppo"
    env_id = args.env or STAND_ID
    mode = args.action_mode or DEFAULT_ACTION_MODE
    seed = 0 if args.seed is None else args.seed
    path = Path(args.hyperparams_file) if args.hyperparams_file else HYPERPARAMS_DIR / f"{algo}.yml"
    try:
        hp = load_hyperparams(algo, env_id, mode, path)
        with open(path) as f:
            key = hyperparams_key(env_id, mode, yaml.safe_load(f))
    except (KeyError, OSError, ValueError) as exc:
        raise ConfigError(str(exc)) from exc
    hp_file = str(path.resolve()) if args.hyperparams_file else f"balance_env.agents:hyperparams/{algo}.yml"
    cfg = RunConfig(algo=algo, env_id=env_id, action_mode=mode, seed=seed, n_timesteps=hp.pop("n_timesteps"),
                    n_envs=hp.pop("n_envs"), env_kwargs=hp.pop("env_kwargs") or {}, hyperparams=hp,
                    source={"hyperparams_file": hp_file, "key": key})
    _apply_hp_overrides(cfg, _cli_hp(args))
    cfg.env_kwargs = {**cfg.env_kwargs, **_parse_env_kwargs(args.env_kwargs)}
    _apply_robot(cfg, args)
    _apply_common_overrides(cfg, args)
    return _finish(cfg, argv)


def read_config(path: str | Path) -> RunConfig:
    """A run's ``config.yml`` (unknown keys are errors)."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        with open(path) as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path} is not valid YAML: {exc}") from exc
    return RunConfig.from_dict(data, str(path))


def _check_same(cfg: RunConfig, args, what: str) -> None:
    for opt, key in (("algo", "algo"), ("env", "env_id"), ("action_mode", "action_mode")):
        v = getattr(args, opt)
        if v is not None and v != getattr(cfg, key):
            raise ConfigError(f"--{opt.replace('_', '-')} {v} conflicts with the {what} ({key}: {getattr(cfg, key)})")


def config_rerun(args, argv) -> RunConfig:
    """A new run with the config of ``--config`` (options given explicitly override it)."""
    old = read_config(args.config)
    _check_same(old, args, f"config {args.config}")
    cfg = RunConfig(algo=old.algo, env_id=old.env_id, action_mode=old.action_mode, seed=old.seed,
                    n_timesteps=old.n_timesteps, n_envs=old.n_envs, env_kwargs=copy.deepcopy(old.env_kwargs),
                    hyperparams=copy.deepcopy(old.hyperparams), training=copy.deepcopy(old.training),
                    source={"config": str(Path(args.config).resolve()), "of": old.source})
    if args.seed is not None:
        cfg.seed = args.seed
    _apply_hp_overrides(cfg, _cli_hp(args))
    cfg.env_kwargs = {**cfg.env_kwargs, **_parse_env_kwargs(args.env_kwargs)}
    _apply_robot(cfg, args)
    _apply_common_overrides(cfg, args)
    if old.env_spec and old.env_spec != yaml.safe_load(dump_yaml(_env_spec(cfg.env_id))):
        warnings.warn(f"the registration of {cfg.env_id} changed since {args.config} was written "
                      f"(then {old.env_spec}); the rerun uses the current one", stacklevel=2)
    return _finish(cfg, argv)


def _resume_folder_message(folder: Path) -> str:
    """Why ``--resume FOLDER`` (a run folder, not a sweep's) is refused, and the checkpoints in it."""
    def steps(p: Path) -> int:
        parts = p.stem.split("_")  # rl_model_<N>_steps
        return int(parts[-2]) if len(parts) >= 2 and parts[-1] == "steps" and parts[-2].isdigit() else -1
    zips = sorted(folder.glob("*.zip")) + sorted((folder / "checkpoints").glob("*.zip"),
                                                 key=lambda p: (steps(p), p.name))
    msg = (f"--resume takes a checkpoint file of a run folder (RUN/checkpoints/rl_model_<N>_steps.zip, "
           f"RUN/final_model.zip or RUN/best_model.zip) or a sweep folder (with sweep.yml); {folder} is a folder")
    if not zips:
        return f"{msg} with no checkpoint (.zip) in it or in its checkpoints/"
    latest = max((p for p in zips if steps(p) >= 0), key=steps, default=None)
    hint = f"; the latest checkpoint is --resume {latest}" if latest is not None else ""
    return f"{msg}; it holds: {', '.join(str(p.relative_to(folder)) for p in zips)}{hint}"


def config_resume(args, argv) -> tuple[RunConfig, Path]:
    """The config of a resumed run (from the checkpoint's run folder) and that folder."""
    ckpt = Path(args.resume)
    if ckpt.is_dir():
        raise ConfigError(_resume_folder_message(ckpt))
    if not ckpt.is_file():
        raise ConfigError(f"checkpoint not found: {ckpt}")
    cfg_path = find_run_config(ckpt)
    if cfg_path is None:
        raise ConfigError(f"no {CONFIG_NAME} in {ckpt.resolve().parent} or its parent: --resume needs a checkpoint "
                          f"inside a run folder written by train.py")
    cfg = read_config(cfg_path)
    _check_same(cfg, args, f"run being resumed ({cfg_path})")
    for opt in ("seed", "hyperparams", "env_kwargs", "hyperparams_file", "config", "robot"):
        if getattr(args, opt) is not None:
            raise ConfigError(f"--{opt.replace('_', '-')} cannot be combined with --resume (the run's "
                              f"{CONFIG_NAME} fixes it); start a new run instead")
    now = versions()
    changed = version_changes(cfg.versions, now)
    if changed and not args.allow_version_change:
        raise ConfigError(f"{cfg_path} was trained with other versions ({'; '.join(changed)}); a resumed run would "
                          f"mix releases. Use the recorded versions, or pass --allow-version-change")
    done = checkpoint_timesteps(ckpt, cfg.algo)
    prev = {"n_timesteps": cfg.n_timesteps, "n_envs": cfg.n_envs, "first_rank": cfg.seeds.get("first_rank", 0)}
    cfg.seeds = {"first_rank": prev["first_rank"] + prev["n_envs"]}  # fresh env ranks, same seed block
    _apply_common_overrides(cfg, args)
    if cfg.n_timesteps <= done:
        raise ConfigError(f"{ckpt} has already done {done} steps >= the run's total {cfg.n_timesteps}; "
                          f"pass a larger --timesteps (the total to reach)")
    result_path = cfg_path.parent / "result.yml"
    try:
        prev["result"] = yaml.safe_load(result_path.read_text()) if result_path.is_file() else None
    except (OSError, yaml.YAMLError):
        prev["result"] = None  # informational only
    cfg.resumed.append({"from": str(ckpt.resolve()), "at_timesteps": done, "command": _command(argv),
                        "previous": prev, "time": _now(), **({"version_changes": changed} if changed else {})})
    cfg.versions = now
    return cfg.validate(), cfg_path.parent


def default_out(cfg: RunConfig) -> Path:
    env = cfg.env_id.split("/")[-1].lower().replace("hoap1", "").split("-v")[0]
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{cfg.algo}_{env}_{cfg.action_mode}_s{cfg.seed}_{stamp}"


def default_sweep_out(cfg: RunConfig, seeds: list[int]) -> Path:
    env = cfg.env_id.split("/")[-1].lower().replace("hoap1", "").split("-v")[0]
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{cfg.algo}_{env}_{cfg.action_mode}_seeds{'-'.join(map(str, seeds))}_{stamp}"


def _sweep_checks(args) -> None:
    """Errors of the sweep options, before anything is read or built."""
    sweep = args.seeds is not None or (args.resume is not None and sweep_mod.is_sweep_folder(args.resume))
    if not sweep:
        for opt in ("backend", "workers", "ray_address"):
            if getattr(args, opt) is not None:
                raise ConfigError(f"--{opt.replace('_', '-')} applies to seed sweeps only (--seeds, or --resume of a "
                                  f"sweep folder)")
        return
    if args.seeds is not None:
        if args.seed is not None:
            raise ConfigError(f"--seed {args.seed} and --seeds {args.seeds} exclude each other: --seed trains one run, "
                              f"--seeds one run per seed")
        if args.resume is not None:
            raise ConfigError("--seeds cannot be combined with --resume: resume a sweep with --resume SWEEP "
                              "(its seeds are in SWEEP/sweep.yml)")
    if args.workers is not None and (isinstance(args.workers, bool) or args.workers < 1):
        raise ConfigError(f"--workers must be an integer >= 1, got {args.workers}")
    if args.backend == "ray":
        sweep_mod.check_ray()
    elif args.ray_address is not None:
        raise ConfigError("--ray-address needs --backend ray")


def seed_task(argv: list[str]) -> SeedTask:
    """The run a sweep's seed trains, from its command line (``argv``: its options,
    ``--seed s --out SWEEP/seed_<s>``, or ``--resume CHECKPOINT``), built and checked
    exactly as ``train.py argv`` would build and check it; no file is written."""
    a = build_parser().parse_args(argv)
    if a.resume:
        cfg, run_dir = config_resume(a, argv)
        out = Path(a.out) if a.out else run_dir
    else:
        cfg = config_rerun(a, argv) if a.config else config_new(a, argv)
        out = Path(a.out) if a.out else default_out(cfg)
    return SeedTask(config=cfg.to_dict(), out=str(out.resolve()), resume=a.resume, force=bool(a.force),
                    verbose=a.verbose, progress=a.progress)


def main_sweep(args, argv: list[str], parser) -> int:
    """``--seeds`` (a new sweep) or ``--resume SWEEP`` (continue one)."""
    backend = args.backend or "local"
    workers = args.workers if args.workers is not None else 1
    try:
        if args.resume is not None:
            sweep = Path(args.resume)
            passthrough = sweep_mod.strip_options(argv, {**sweep_mod.SWEEP_OPTIONS, "--timesteps": True})
            manifest, plan = sweep_mod.plan_resume(sweep, args.timesteps, passthrough)
            # a resumed sweep runs as it was started unless told otherwise
            backend = args.backend or manifest.get("backend") or "local"
            if args.workers is None:
                workers = int(manifest.get("workers") or 1)
            if backend not in BACKENDS:
                raise ConfigError(f"{sweep / sweep_mod.SWEEP_NAME} names backend {backend!r}; choose one of "
                                  f"{', '.join(BACKENDS)} with --backend")
            if backend == "ray" and args.backend is None:
                sweep_mod.check_ray()
            manifest.setdefault("resumed", []).append({"command": _command(argv), "time": _now(),
                                                       "backend": backend})
            manifest["backend"], manifest["workers"] = backend, workers
        else:
            try:
                seeds = parse_seeds(args.seeds)
            except ValueError as exc:
                raise ConfigError(str(exc)) from exc
            first = copy.copy(args)
            first.seed, first.seeds = seeds[0], None
            cfg0 = config_rerun(first, argv) if args.config else config_new(first, argv)
            sweep = Path(args.out) if args.out else default_sweep_out(cfg0, seeds)
            if sweep_mod.is_sweep_folder(sweep) and not args.force:
                raise ConfigError(f"{sweep} already holds a sweep ({sweep_mod.SWEEP_NAME}); continue it with --resume "
                                  f"{sweep}, choose another --out, or pass --force")
            plan = sweep_mod.plan_new(argv, seeds, sweep, args.force)
            manifest = sweep_mod.new_manifest(argv, seeds, backend, workers)
        tasks = {item["seed"]: seed_task(item["argv"]) for item in plan if item["action"] != "skip"}
    except ConfigError as exc:
        parser.error(str(exc))
    if args.config_only:
        sys.stdout.write(dump_yaml({**manifest, "seeds": plan}))
        return 0
    print(f"sweep folder: {sweep}  (seeds {', '.join(str(it['seed']) for it in plan)}; backend {backend}, "
          f"{workers} worker(s))", flush=True)
    try:
        return sweep_mod.run_sweep(manifest, plan, sweep.resolve(), backend, workers, args.ray_address, tasks)
    except (ConfigError, BalanceEnvLockedError) as exc:
        parser.error(str(exc))


# ---------------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (argparse exits 2 on a bad one)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        _sweep_checks(args)
    except ConfigError as exc:
        parser.error(str(exc))
    if args.seeds is not None or (args.resume is not None and sweep_mod.is_sweep_folder(args.resume)):
        return main_sweep(args, argv, parser)
    try:
        if args.config and args.resume:
            raise ConfigError("--config and --resume exclude each other (a resume reads the run's own config)")
        if args.resume:
            cfg, run_dir = config_resume(args, argv)
            out = Path(args.out) if args.out else run_dir
        else:
            cfg = config_rerun(args, argv) if args.config else config_new(args, argv)
            out = Path(args.out) if args.out else default_out(cfg)
        if args.config_only:
            if not args.resume and (out / CONFIG_NAME).exists() and not args.force:
                raise ConfigError(f"{out} already holds a run ({CONFIG_NAME}); choose another --out, pass --force, "
                                  f"or --resume one of its checkpoints")
            sys.stdout.write(dump_yaml(cfg.to_dict()))
            return 0
        # the run folder's lock first: a second writer is refused before anything is checked or written
        result = run_training(cfg, out, resume=args.resume, force=args.force, progress=args.progress,
                              verbose=args.verbose)
    except (ConfigError, BalanceEnvLockedError) as exc:
        parser.error(str(exc))
    except BalanceEnvWriteError as exc:  # the disk full: one line, no usage (the command line was right)
        parser.exit(2, f"{parser.prog}: error: {exc}\n")
    return 130 if result["status"] == "interrupted" else 0
