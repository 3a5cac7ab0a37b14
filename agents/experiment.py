"""One training run: :class:`Experiment` sets up (envs, normalisation, model, logger,
callbacks), learns, and saves (final model, statistics, ``result.yml``).

Nothing is written into the run folder before :meth:`Experiment.setup` has checked what a
resume loads (model, VecNormalize statistics, replay buffer) against the env; the caller
writes ``config.yml`` after ``setup``.  Ctrl-C or SIGTERM during :meth:`Experiment.learn`
stops at the next env step and saves (status ``interrupted``).

**What a resume unpickles.**  Continuing training needs what only SB3's own loader
restores: the optimiser state, the step and update counters, the episode-info buffers,
the schedules, SAC's entropy coefficient (and its replay buffer, a pickle by SB3's
format).  So ``--resume`` loads the checkpoint with ``PPO.load`` / ``SAC.load``, which
unpickles the objects stored in the zip: resume only run folders you wrote (or trust).
The VecNormalize statistics, which need no pickle, are read from the ``.npz`` saved beside
the ``.pkl`` (a run saved before the ``.npz`` existed: its ``.pkl`` through the restricted
unpickler of :mod:`balance_env.agents.safeload`) and restored into a fresh
``VecNormalize``, exactly as ``VecNormalize.load`` would.  Scoring an agent never needs
any of this (:func:`balance_env.agents.load_agent` unpickles nothing).
"""

from __future__ import annotations

import datetime
import pickle
import signal
import threading
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import torch
import yaml
from stable_baselines3.common.callbacks import CallbackList
from stable_baselines3.common.logger import Logger, make_output_format
from stable_baselines3.common.vec_env import VecNormalize

from .callbacks import (
    AtomicCheckpointCallback,
    RolloutStatsCallback,
    SaveBestCallback,
    SeededEvalCallback,
    StopAtTimesteps,
    StopOnRequest,
    rollout_timesteps,
    uninterrupted_end,
)
from .config import ConfigError, RunConfig
from .envs import limit_threads, make_vec_env
from .files import (
    atomic_write_text,
    dump_yaml,
    find_companion,
    find_vecnormalize,
    save_model_atomic,
    save_replay_buffer_atomic,
    save_vecnormalize_atomic,
)
from .models import build_model, get_algo_class
from .safeload import read_obs_normalization

__all__ = ["Experiment"]


class Experiment:
    """Train ``cfg`` into the folder ``out``, from scratch or from the checkpoint ``resume``.

    Usage: ``exp = Experiment(cfg, out); exp.setup(); result = exp.learn()``.  After
    :meth:`setup`: ``model``, ``venv``, ``eval_env``, ``callbacks``, ``start_timesteps``
    and ``notes`` (what a resume loaded)."""

    def __init__(self, cfg: RunConfig, out: str | Path, resume: str | Path | None = None, progress: bool = False,
                 verbose: int = 0):
        self.cfg, self.out, self.verbose, self.progress = cfg, Path(out), verbose, progress
        self.resume = Path(resume) if resume is not None else None
        self.model: Any = None
        self.venv: Any = None
        self.eval_env: Any = None
        self.callbacks: list = []
        self.notes: list[str] = []
        self.start_timesteps = 0
        self._stats = None  # a resume's VecNormalize statistics (safeload.ObsNormalization)
        self.log_interval = 1 if cfg.algo == "ppo" else 4

    # ------------------------------------------------------------------ set up
    def _check_resume(self) -> None:
        """Load what a resume needs once, without touching the run folder, and compare
        it with the env: a failed resume leaves the folder as it was.  The model is
        loaded with SB3's full loader (the run folder is the user's own: see the module
        docstring)."""
        cfg, resume = self.cfg, self.resume
        probe = gym.make(cfg.env_id, action_mode=cfg.action_mode, **cfg.env_kwargs)
        spaces = {"observation_space": probe.observation_space, "action_space": probe.action_space}
        probe.close()
        cls = get_algo_class(cfg.algo)
        try:
            model = cls.load(resume, env=None, device=cfg.training.device, print_system_info=False)
        except Exception as exc:
            raise ConfigError(f"{resume} is not a valid SB3 {cfg.algo.upper()} model "
                              f"({type(exc).__name__}: {exc})") from exc
        for what, space in spaces.items():
            if getattr(model, what).shape != space.shape:
                raise ConfigError(f"{resume}: the model's {what} has shape {getattr(model, what).shape}, the "
                                  f"run's env ({cfg.env_id}, {cfg.action_mode}) has {space.shape}")
        if cfg.normalize() is not None:
            pkl, tried = find_vecnormalize(resume)
            if pkl is None:
                raise ConfigError(f"no VecNormalize statistics for {resume}; tried {', '.join(str(c) for c in tried)}")
            try:
                self._stats = read_obs_normalization(pkl)
            except Exception as exc:
                raise ConfigError(f"{pkl} is not a valid VecNormalize statistics file ({exc})") from exc
            if self._stats.shape != spaces["observation_space"].shape:
                raise ConfigError(f"{pkl} holds no VecNormalize statistics for observations of shape "
                                  f"{spaces['observation_space'].shape}")
        if cfg.algo == "sac":
            rb, _ = find_companion(resume, "replay_buffer")
            if rb is not None:
                try:
                    with open(rb, "rb") as f:
                        n = int(pickle.load(f).n_envs)
                except Exception as exc:
                    raise ConfigError(f"{rb} is not a valid replay buffer ({type(exc).__name__}: {exc})") from exc
                if n != cfg.n_envs:
                    raise ConfigError(f"{rb} was saved with {n} env(s); resume with --n-envs {n} (the run would "
                                      f"use {cfg.n_envs})")

    def setup(self) -> Experiment:
        """Build envs, normalisation, model (new, or loaded from ``resume``), logger and
        callbacks; nothing is trained or saved yet."""
        cfg, out, resume = self.cfg, self.out, self.resume
        self._stats = None
        limit_threads(1)
        tr = cfg.training
        torch.set_num_threads(int(tr.torch_threads))
        if resume is not None:
            self._check_resume()
        out.mkdir(parents=True, exist_ok=True)
        algo, hp, seed, n_envs = cfg.algo, cfg.hyperparams_entry(), cfg.seed, cfg.n_envs
        segment = len(cfg.resumed) if resume is not None else 0
        tag = f"_resume{segment}" if segment else ""
        norm = cfg.normalize()
        notes = self.notes

        subproc = None if tr.vec_env == "auto" else tr.vec_env == "subproc"
        venv = make_vec_env(cfg.env_id, cfg.action_mode, cfg.env_kwargs, n_envs, monitor_dir=out / "monitor",
                            prefix=f"train{tag}", subproc=subproc)
        venv.seed(cfg.seeds["train_envs"][0])
        self.venv = venv
        try:
            if resume is not None:
                if norm is not None:
                    venv = self.venv = self._stats.vecnormalize(venv, training=True)
                    venv.norm_reward = bool(norm["norm_reward"])
                    notes.append(f"VecNormalize statistics from {self._stats.source}")
                model = get_algo_class(algo).load(resume, env=venv, device=tr.device, print_system_info=False)
                if algo == "sac":
                    rb, tried = find_companion(resume, "replay_buffer")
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
                    venv = self.venv = VecNormalize(venv, gamma=float(hp.get("gamma", 0.99)), **norm)
                model = build_model(algo, venv, hp, seed=seed, device=tr.device, verbose=self.verbose)

            logger_formats = [make_output_format("csv", str(out), tag)]
            if self.verbose:
                logger_formats.insert(0, make_output_format("stdout", str(out)))
            tb_dir = out / "tensorboard" if not tr.tensorboard_log else Path(tr.tensorboard_log) / out.name
            logger_formats.append(make_output_format("tensorboard", str(tb_dir)))
            model.set_logger(Logger(folder=str(out), output_formats=logger_formats))

            callbacks: list = [RolloutStatsCallback()]
            if tr.checkpoint_freq > 0:
                callbacks.append(AtomicCheckpointCallback(
                    save_freq=max(tr.checkpoint_freq // n_envs, 1), save_path=str(out / "checkpoints"),
                    name_prefix="rl_model", save_vecnormalize=True,
                    save_replay_buffer=bool(hp.get("save_replay_buffer", False))))
            if tr.eval_freq > 0:
                eval_env = self.eval_env = make_vec_env(cfg.env_id, cfg.action_mode, cfg.env_kwargs, 1,
                                                        subproc=False)
                if norm is not None:
                    eval_env = self.eval_env = VecNormalize(eval_env, training=False, norm_obs=norm["norm_obs"],
                                                            norm_reward=False, clip_obs=norm.get("clip_obs", 10.0))
                eval_cb = SeededEvalCallback(
                    eval_env, eval_seed=cfg.seeds["eval_env"], n_eval_episodes=tr.eval_episodes,
                    eval_freq=max(tr.eval_freq // n_envs, 1), log_path=str(out / f"eval{tag}") if tag else str(out),
                    best_model_save_path=None, deterministic=True, callback_on_new_best=SaveBestCallback(out),
                    verbose=self.verbose)
                best = out / "best_model.yml"
                if resume is not None and best.is_file():
                    with open(best) as f:
                        eval_cb.best_mean_reward = float((yaml.safe_load(f) or {}).get("mean_reward", float("-inf")))
                callbacks.append(eval_cb)
        except BaseException:
            self.close()
            raise
        self.model, self.callbacks, self.start_timesteps = model, callbacks, int(model.num_timesteps)
        # SB3 schedules checkpoints and evaluations by the callback's own call count, which a
        # resumed run would restart from 0 (a run resumed at 752,764 steps then evaluated at
        # 852,764, ...).  Counting the steps already done keeps both on the multiples of
        # their period, the same steps as a run that never stopped.
        for cb in callbacks:
            if isinstance(cb, (AtomicCheckpointCallback, SeededEvalCallback)):
                cb.n_calls = self.start_timesteps // n_envs
        return self

    def close(self) -> None:
        """Close the envs and the model's logger (its ``progress.csv`` and TensorBoard
        files stay open otherwise, also when training ended with an error)."""
        for env in (self.venv, self.eval_env):
            if env is not None:
                try:
                    env.close()
                except Exception:  # workers already gone after a Ctrl-C
                    pass
        logger = getattr(getattr(self, "model", None), "_logger", None)
        if logger is not None:
            logger.close()

    # ------------------------------------------------------------------ learn, save
    def learn(self) -> dict:
        """Train to ``cfg.n_timesteps`` total steps; saves the final model and statistics
        (also on KeyboardInterrupt / SIGTERM) and ``RUN/result.yml``; returns the result."""
        cfg, model = self.cfg, self.model
        remaining = cfg.n_timesteps - model.num_timesteps
        if remaining <= 0:
            self.close()
            raise ConfigError(f"the model has already done {model.num_timesteps} steps >= the run's total "
                              f"{cfg.n_timesteps}; pass a larger --timesteps")
        status, error = "completed", None
        stop = StopOnRequest()
        callbacks = [*self.callbacks, stop]
        total = remaining
        if self.resume is not None:
            total, end = self._resumed_total(remaining)
            if end is not None:
                callbacks.append(StopAtTimesteps(end))

        def request_stop(signum, frame):  # the first Ctrl-C/SIGTERM: stop at the next step, then save
            if stop.requested:  # the second: stop now
                raise KeyboardInterrupt(f"signal {signum}")
            stop.requested = True

        handlers = {}
        if threading.current_thread() is threading.main_thread():
            handlers = {sig: signal.signal(sig, request_stop) for sig in (signal.SIGINT, signal.SIGTERM)}
        t0 = time.perf_counter()
        try:
            model.learn(total_timesteps=total, callback=CallbackList(callbacks),
                        log_interval=self.log_interval, reset_num_timesteps=self.resume is None,
                        progress_bar=self.progress)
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
            previous = signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the save
            try:
                result = self.save(status, error, wall)
            except OSError:  # BalanceEnvWriteError too: the disk full
                if status != "error":
                    raise
                # the run failed already (e.g. a checkpoint on a full disk): its own error is the one to
                # report, once; the result.yml that could not be written on top of it is not another
            finally:
                signal.signal(signal.SIGINT, previous)
                self.close()
        return result

    def _resumed_total(self, remaining: int) -> tuple[int, int | None]:
        """What a resumed run hands ``learn`` so that it ends where the same run ends when
        it never stops: (SB3's ``total_timesteps``, the step to stop at or None).

        ``cfg.n_timesteps`` is the target of the whole run.  A run that never stops ends
        at the first multiple of the rollout length at or above it
        (:func:`~balance_env.agents.callbacks.uninterrupted_end`: PPO ``n_steps * n_envs``).
        A resumed run collects whole rollouts from the step it resumed at, which is
        seldom on that grid, so on its own it ends elsewhere: before, resumed at 2,048
        steps with rollouts of 4,096 and a target of 4,096, it ended at 6,144 (the run
        that never stopped: 4,096); resumed at 128 with rollouts of 256 and a target of
        384, at 384 (never stopped: 512).  Here the learn target reaches the same end
        (only when the resumed rollouts would stop short of it is SB3's total, hence its
        schedules' denominator, raised to it) and :class:`StopAtTimesteps` ends the run
        there when the last rollout would step over it (that partial rollout is not
        trained on)."""
        start = int(self.model.num_timesteps)
        rollout = rollout_timesteps(self.model)
        if not rollout:
            return remaining, None
        end = uninterrupted_end(self.cfg.n_timesteps, rollout)
        total = remaining
        if start + -(-total // rollout) * rollout < end:  # the resumed rollouts would stop short of the end
            total = end - start
        natural = start + -(-total // rollout) * rollout
        return total, (end if natural > end else None)

    def save(self, status: str, error: str | None, wall: float) -> dict:
        """Write the final model, its statistics (and SAC's replay buffer if asked) unless
        the run failed, then ``result.yml``; returns the result."""
        cfg, out, model = self.cfg, self.out, self.model
        saved = []
        if status != "error":
            vn = model.get_vec_normalize_env()
            if vn is not None:
                saved.append(save_vecnormalize_atomic(vn, out / "vecnormalize.pkl"))
            if cfg.algo == "sac" and cfg.hyperparams.get("save_replay_buffer", False):
                saved.append(save_replay_buffer_atomic(model, out / "replay_buffer.pkl"))
            saved.insert(0, save_model_atomic(model, out / "final_model.zip"))
        steps = int(model.num_timesteps) - self.start_timesteps
        result = {"status": status, "error": error, "start_timesteps": self.start_timesteps,
                  "num_timesteps": int(model.num_timesteps), "target_timesteps": cfg.n_timesteps,
                  "wall_time_s": round(wall, 3), "steps_per_s": round(steps / wall, 2) if wall > 0 else None,
                  "n_envs": cfg.n_envs, "saved": [p.name for p in saved], "notes": self.notes,
                  "finished": datetime.datetime.now().astimezone().isoformat(timespec="seconds")}
        atomic_write_text(out / "result.yml", dump_yaml(result))
        return result
