"""Training callbacks (SB3): rollout statistics, the seeded evaluation, atomic
checkpoints and best-model saving, a stop flag for signals, and the zero-initialised start
for rl-zoo3.

TensorBoard scalars added to SB3's own:

* ``rollout/com_error_mean``: mean of ``info["com_error"]`` (m) over the training steps
  since the previous log dump (for PPO: one rollout).
* ``actions/mean``, ``actions/std``, ``actions/abs_max``: over every component of the
  actions sent to the envs (PPO: after clipping) since the previous dump.
* ``eval/fall_rate``: share of evaluation episodes that ended in a fall, ``1 -
  eval/success_rate`` (SB3's EvalCallback collects ``info["is_success"]``, which the env
  sets on every step).
* ``eval/com_error_mean``: mean ``info["com_error"]`` over the evaluation steps.

The progress bar is SB3's (``learn(progress_bar=True)``).
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback

from .files import atomic_write, atomic_write_text, dump_yaml, save_model_atomic, save_vecnormalize_atomic
from .models import zero_init_policy

__all__ = ["RolloutStatsCallback", "SeededEvalCallback", "SaveBestCallback", "AtomicCheckpointCallback",
           "StopOnRequest", "StopAtTimesteps", "ZeroInitCallback", "rollout_timesteps", "uninterrupted_end"]


class RolloutStatsCallback(BaseCallback):
    """Logs ``rollout/com_error_mean`` and ``actions/{mean,std,abs_max}``.

    The statistics cover every step since the logger's last dump: they are recorded on
    every step (cheap), and reset when the logger has dumped since the last record.
    """

    MARK = "actions/mean"

    def __init__(self, verbose: int = 0):
        super().__init__(verbose)
        self._reset()

    def _reset(self):
        self._com_sum, self._com_n = 0.0, 0
        self._a_sum, self._a_sq, self._a_n, self._a_max = 0.0, 0.0, 0, 0.0

    def _on_step(self) -> bool:
        if self.MARK not in self.logger.name_to_value:
            self._reset()  # dumped since our last record: start a new window
        for info in self.locals.get("infos", ()):
            e = info.get("com_error")
            if e is not None and np.isfinite(e):
                self._com_sum += float(e)
                self._com_n += 1
        a = self.locals.get("clipped_actions", self.locals.get("actions"))
        if a is not None:
            a = np.asarray(a, dtype=np.float64)
            self._a_sum += float(a.sum())
            self._a_sq += float(np.square(a).sum())
            self._a_n += a.size
            self._a_max = max(self._a_max, float(np.abs(a).max(initial=0.0)))
        if self._com_n:
            self.logger.record("rollout/com_error_mean", self._com_sum / self._com_n)
        if self._a_n:
            mean = self._a_sum / self._a_n
            self.logger.record("actions/mean", mean)
            self.logger.record("actions/std", float(np.sqrt(max(self._a_sq / self._a_n - mean * mean, 0.0))))
            self.logger.record("actions/abs_max", self._a_max)
        return True


class SeededEvalCallback(EvalCallback):
    """SB3's EvalCallback, plus what it does not do: (1) reseed the held-out eval env with
    ``eval_seed`` before every evaluation, so every evaluation sees the same pushes and
    evaluations are comparable; (2) log ``eval/fall_rate`` (from EvalCallback's own
    success buffer) and ``eval/com_error_mean`` with the same step as SB3's ``eval/*``."""

    def __init__(self, eval_env, eval_seed: int | None = None, **kwargs):
        super().__init__(eval_env, **kwargs)
        self.eval_seed = eval_seed
        self._com: list[float] = []

    @property
    def last_fall_rate(self) -> float | None:
        """Fall rate of the latest evaluation (None before the first)."""
        return 1.0 - float(np.mean(self._is_success_buffer)) if self._is_success_buffer else None

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            if self.eval_seed is not None:
                self.eval_env.seed(int(self.eval_seed))
            self._com = []
        return super()._on_step()

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        e = locals_["info"].get("com_error")
        if e is not None and np.isfinite(e):
            self._com.append(float(e))
            self.logger.record("eval/com_error_mean", float(np.mean(self._com)))
        if locals_["done"] and self._is_success_buffer:
            # recorded before EvalCallback dumps the eval/* values, with the same step
            self.logger.record("eval/fall_rate", self.last_fall_rate)


class SaveBestCallback(BaseCallback):
    """``callback_on_new_best`` of the evaluation: saves ``best_model.zip``, its
    VecNormalize statistics ``best_model_vecnormalize.pkl`` (and ``.npz``) and ``best_model.yml``
    (mean reward, fall rate, step), all atomically, in ``folder``."""

    def __init__(self, folder: str | Path, verbose: int = 0):
        super().__init__(verbose)
        self.folder = Path(folder)

    def _on_step(self) -> bool:
        parent = self.parent
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            save_vecnormalize_atomic(vn, self.folder / "best_model_vecnormalize.pkl")
        save_model_atomic(self.model, self.folder / "best_model.zip")
        info = {"num_timesteps": int(self.num_timesteps),
                "mean_reward": float(parent.best_mean_reward) if parent is not None else None,
                "fall_rate": getattr(parent, "last_fall_rate", None)}
        atomic_write_text(self.folder / "best_model.yml", dump_yaml(info))
        if self.verbose:
            print(f"new best model at {self.num_timesteps} steps: {info}")
        return True


class AtomicCheckpointCallback(CheckpointCallback):
    """SB3's CheckpointCallback (same file names), but every file is written to a
    temporary name and renamed into place, companions (VecNormalize statistics, replay
    buffer) before the model: a kill at any moment leaves the previous checkpoints intact
    and never a torn zip, and a checkpoint zip that exists has its statistics."""

    def _on_step(self) -> bool:
        if self.n_calls % self.save_freq == 0:
            path = self._checkpoint_path(extension="zip")
            written: list[Path] = []  # this checkpoint's new companions, removed again if the model cannot be saved
            before = {p for p in Path(self.save_path).glob("*") if p.is_file()} if Path(self.save_path).is_dir() \
                else set()
            try:
                if self.save_replay_buffer and getattr(self.model, "replay_buffer", None) is not None:
                    written.append(Path(self._checkpoint_path("replay_buffer_", extension="pkl")))
                    atomic_write(written[-1], self.model.save_replay_buffer)
                vn = self.model.get_vec_normalize_env()
                if self.save_vecnormalize and vn is not None:
                    stats = Path(self._checkpoint_path("vecnormalize_", extension="pkl"))
                    written += [stats, stats.with_suffix(".npz")]
                    save_vecnormalize_atomic(vn, stats)  # + .npz
                atomic_write(path, self.model.save)
            except BaseException:  # e.g. the disk full: no half checkpoint is left to be found by --resume
                for p in written:
                    if p not in before:
                        with contextlib.suppress(OSError):
                            p.unlink(missing_ok=True)
                raise
            if self.verbose >= 2:
                print(f"Saving model checkpoint to {path}")
        return True


class StopOnRequest(BaseCallback):
    """Ends ``learn()`` at the next env step once :attr:`requested` is set (by a signal
    handler).  Stopping this way, rather than raising ``KeyboardInterrupt`` from the
    handler, never interrupts compiled code (Numba kernels, PyTorch) half-way: an
    exception raised inside their callbacks into Python can surface as a
    ``SystemError`` instead of the interrupt."""

    def __init__(self, verbose: int = 0):
        super().__init__(verbose)
        self.requested = False

    def _on_step(self) -> bool:
        return not self.requested


class StopAtTimesteps(BaseCallback):
    """Ends ``learn()`` once the step counter reaches ``end`` (a resumed run that would
    step over the step where the same run without the interruption ends, see
    :func:`uninterrupted_end`).  The rollout it cuts short is not trained on."""

    def __init__(self, end: int, verbose: int = 0):
        super().__init__(verbose)
        self.end = int(end)

    def _on_step(self) -> bool:
        return self.num_timesteps < self.end


def rollout_timesteps(model) -> int | None:
    """Env steps (all envs) that one ``collect_rollouts`` of ``model`` adds to its step
    counter: PPO ``n_steps * n_envs``; an off-policy algorithm ``train_freq * n_envs``
    when ``train_freq`` counts steps; None when it counts episodes (not known ahead)."""
    n_envs = int(model.n_envs)
    if hasattr(model, "n_steps") and hasattr(model, "rollout_buffer"):  # on-policy (PPO)
        return int(model.n_steps) * n_envs
    freq = getattr(model, "train_freq", None)
    unit = getattr(getattr(freq, "unit", None), "value", None)
    if unit == "step":
        return int(freq.frequency) * n_envs
    return None


def uninterrupted_end(target: int, rollout: int | None) -> int:
    """The step counter at which a run that starts at 0 and never stops ends for
    ``learn(target)``: SB3 collects whole rollouts until the counter reaches the target,
    so the first multiple of ``rollout`` at or above ``target`` (``target`` itself when
    the rollout length is not known ahead)."""
    if not rollout:
        return int(target)
    return -(-int(target) // rollout) * rollout


class ZeroInitCallback(BaseCallback):
    """The zero-initialised start for trainers that build the model themselves
    (rl-zoo3: ``callback: balance_env.agents.callbacks.ZeroInitCallback`` in the
    hyperparameter entry).  Before the first step of a fresh model it applies
    :func:`~balance_env.agents.models.zero_init_policy` with the model's
    ``policy_kwargs["log_std_init"]``; a model that has already trained is left alone."""

    def _on_training_start(self) -> None:
        if self.model.num_timesteps == 0:
            zero_init_policy(self.model, (self.model.policy_kwargs or {}).get("log_std_init"))

    def _on_step(self) -> bool:
        return True
