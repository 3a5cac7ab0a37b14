"""Training callbacks: rollout statistics, fall-rate evaluation, best-model saving,
and a tqdm progress bar (SB3's own bar needs ``rich``, which is not a dependency).

TensorBoard scalars added to SB3's own:

* ``rollout/com_error_mean``: mean of ``info["com_error"]`` (m) over the training steps
  since the previous log dump (for PPO: one rollout).
* ``actions/mean``, ``actions/std``, ``actions/abs_max``: over every component of the
  actions sent to the envs (PPO: after clipping) since the previous dump.
* ``eval/fall_rate``: share of evaluation episodes that ended in a fall,
  ``1 - eval/success_rate`` (from ``info["is_success"]``; ``info["fallen"]`` of the last
  step when an episode ends without ``is_success``, e.g. cut by a TimeLimit).
* ``eval/com_error_mean``: mean ``info["com_error"]`` over the evaluation steps.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from .common import atomic_write_text, dump_yaml, save_model_atomic, save_vecnormalize_atomic

__all__ = ["RolloutStatsCallback", "FallRateEvalCallback", "SaveBestCallback", "TqdmCallback", "StopOnRequest"]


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


class FallRateEvalCallback(EvalCallback):
    """EvalCallback that (1) reseeds the held-out eval env with ``eval_seed`` before
    every evaluation, so every evaluation sees the same pushes, and (2) logs
    ``eval/fall_rate`` and ``eval/com_error_mean`` next to SB3's ``eval/*``."""

    def __init__(self, eval_env, eval_seed: int | None = None, **kwargs):
        super().__init__(eval_env, **kwargs)
        self.eval_seed = eval_seed
        self.last_fall_rate: float | None = None
        self._falls: list[bool] = []
        self._com: list[float] = []

    def _on_step(self) -> bool:
        if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
            if self.eval_seed is not None:
                self.eval_env.seed(int(self.eval_seed))
            self._falls, self._com = [], []
        return super()._on_step()

    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        info = locals_["info"]
        e = info.get("com_error")
        if e is not None and np.isfinite(e):
            self._com.append(float(e))
            self.logger.record("eval/com_error_mean", float(np.mean(self._com)))
        if locals_["done"]:
            ok = info.get("is_success")
            fell = (not ok) if ok is not None else bool(info.get("fallen", False))
            self._falls.append(fell)
            self.last_fall_rate = float(np.mean(self._falls))
            # recorded before EvalCallback dumps the eval/* values, with the same step
            self.logger.record("eval/fall_rate", self.last_fall_rate)


class SaveBestCallback(BaseCallback):
    """``callback_on_new_best`` of the EvalCallback: saves ``best_model.zip``, its
    VecNormalize statistics ``best_model_vecnormalize.pkl`` and ``best_model.yml``
    (mean reward, fall rate, step), all atomically, in ``folder``."""

    def __init__(self, folder: str | Path, verbose: int = 0):
        super().__init__(verbose)
        self.folder = Path(folder)

    def _on_step(self) -> bool:
        parent = self.parent
        save_model_atomic(self.model, self.folder / "best_model.zip")
        vn = self.model.get_vec_normalize_env()
        if vn is not None:
            save_vecnormalize_atomic(vn, self.folder / "best_model_vecnormalize.pkl")
        info = {"num_timesteps": int(self.num_timesteps),
                "mean_reward": float(parent.best_mean_reward) if parent is not None else None,
                "fall_rate": getattr(parent, "last_fall_rate", None)}
        atomic_write_text(self.folder / "best_model.yml", dump_yaml(info))
        if self.verbose:
            print(f"new best model at {self.num_timesteps} steps: {info}")
        return True


class TqdmCallback(BaseCallback):
    """A tqdm progress bar over the run's total steps (continues from the step counter on
    a resume)."""

    def __init__(self, total_timesteps: int, verbose: int = 0):
        super().__init__(verbose)
        self.total = int(total_timesteps)
        self.bar = None

    def _on_training_start(self) -> None:
        from tqdm.auto import tqdm

        self.bar = tqdm(total=self.total, initial=min(self.num_timesteps, self.total), unit="step",
                        dynamic_ncols=True, file=sys.stderr, smoothing=0.05)

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(max(0, min(self.num_timesteps, self.total) - self.bar.n))
        return True

    def _on_training_end(self) -> None:
        self.close()

    def close(self):
        if self.bar is not None:
            self.bar.refresh()
            self.bar.close()
            self.bar = None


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
