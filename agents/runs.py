"""One training run as a function: :func:`run_training` trains a :class:`RunConfig` into a
run folder, from scratch or from a checkpoint.  ``train.py`` calls it for a single run,
and :mod:`.sweep` for every seed of a sweep (in this process, in a child process or in a
Ray task): there is no command line between a sweep and its seeds.

**One writer per run folder.**  The run holds the folder's lock
(:func:`balance_env.fileio.folder_lock`, an ``fcntl.flock`` on ``RUN/.lock`` that names
its pid) from before anything is written until its last file is saved.  A second writer
(a second ``train.py --out RUN``, a ``--resume`` of one of its checkpoints, a sweep
resumed while a seed of its killed predecessor still trains) is refused with a
:class:`~balance_env.errors.BalanceEnvLockedError` naming the holder's pid, and writes
nothing.  The lock goes with the process, however it ends.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import zipfile
from pathlib import Path

from balance_env.fileio import folder_lock

from .config import ConfigError, RunConfig
from .experiment import Experiment
from .files import CONFIG_NAME, atomic_write_text, dump_yaml, move_run_aside

__all__ = ["LOCK_WHAT", "checkpoint_timesteps", "run_training", "probe_unlocked"]

#: What a run folder's lock says its holder writes there.
LOCK_WHAT = "a training run (train.py)"
_LOCK_HINT = "or train into another --out"


def checkpoint_timesteps(path: str | Path, algo: str) -> int:
    """The step counter saved in an SB3 zip (read without building the model)."""
    path = Path(path)
    try:
        with zipfile.ZipFile(path) as zf:
            data = json.loads(zf.read("data"))
        return int(data["num_timesteps"])
    except (zipfile.BadZipFile, KeyError, ValueError, TypeError, OSError) as exc:
        raise ConfigError(f"{path} is not a valid SB3 {algo.upper()} model ({type(exc).__name__}: {exc})") from exc


def probe_unlocked(folder: str | Path, what: str = LOCK_WHAT, hint: str = _LOCK_HINT) -> None:
    """Raise :class:`~balance_env.errors.BalanceEnvLockedError` (naming the holder's pid)
    if a live process holds the lock of ``folder``; else return, leaving the folder as
    it was (a folder the probe had to create is removed again)."""
    with folder_lock(folder, what, hint=hint):
        pass


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def run_training(cfg: RunConfig, out: str | Path, *, resume: str | Path | None = None, force: bool = False,
                 progress: bool | None = None, verbose: int = 0) -> dict:
    """Train ``cfg`` into the folder ``out`` (from the checkpoint ``resume``, in its run
    folder, if given) and return the run's result (``RUN/result.yml``: status
    ``completed`` or ``interrupted``, the step counts, wall time, steps/s).

    Holds the lock of ``out`` throughout (see the module docstring); under it, a folder
    that already holds a run (its ``config.yml``) is refused unless ``force`` (its run
    files are first moved to ``RUN.replaced-<time>/``) or ``resume``.  Nothing is written
    before :meth:`Experiment.setup` has checked what a resume loads; ``config.yml`` is
    written after it.  Ctrl-C or SIGTERM stops at the next env step and saves (status
    ``interrupted``); the handlers are those of this call only (restored on return), and
    installed only in the main thread.  ``progress``: SB3's progress bar (None: when
    stderr is a terminal).

    Raises :class:`~.config.ConfigError` (a bad resume, a folder that holds a run) and
    :class:`~balance_env.errors.BalanceEnvLockedError` (another process writes ``out``),
    both before anything is written.
    """
    out = Path(out)
    progress = sys.stderr.isatty() if progress is None else bool(progress)
    with folder_lock(out, LOCK_WHAT, hint=_LOCK_HINT):
        if resume is None and (out / CONFIG_NAME).exists() and not force:
            raise ConfigError(f"{out} already holds a run ({CONFIG_NAME}); choose another --out, pass --force, "
                              f"or --resume one of its checkpoints")
        if force and resume is None:
            moved = move_run_aside(out)
            if moved is not None:
                print(f"--force: moved the previous run's files from {out} to {moved}", flush=True)
        handlers = {}
        # Ctrl-C and SIGTERM end training with a save, even when started from a shell that
        # ignores SIGINT for background jobs
        if threading.current_thread() is threading.main_thread():
            handlers = {signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
                        signal.SIGTERM: signal.signal(signal.SIGTERM, _raise_interrupt)}
        try:
            exp = Experiment(cfg, out, resume=resume, progress=progress, verbose=verbose).setup()
            atomic_write_text(out / CONFIG_NAME, dump_yaml(cfg.to_dict()))
            print(f"run folder: {out}  ({cfg.algo} {cfg.env_id} {cfg.action_mode}, seed {cfg.seed}, "
                  f"{exp.start_timesteps} -> {cfg.n_timesteps} steps, {cfg.n_envs} env(s))", flush=True)
            for note in exp.notes:
                print(f"note: {note}", flush=True)
            result = exp.learn()
        finally:
            for sig, previous in handlers.items():
                signal.signal(sig, previous)
    print(f"{result['status']}: {result['num_timesteps']} steps, {result['steps_per_s']} steps/s; "
          f"saved {', '.join(result['saved'])} in {out}", flush=True)
    return result
