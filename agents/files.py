"""Run-folder files: YAML dumps, atomic writes with shared permissions, companion files
(VecNormalize statistics, replay buffers) and the run's ``config.yml``.

VecNormalize statistics are saved twice, side by side: ``<name>.pkl`` (SB3's pickle, which
``VecNormalize.load`` and rl-zoo3 read) and ``<name>.npz`` (the same statistics as arrays,
which :mod:`balance_env.agents.safeload` reads without unpickling anything);
:func:`find_vecnormalize` prefers the ``.npz`` of each candidate name.

Every file of a run is written to a temporary file in the same folder and renamed into
place (``os.replace``), so a kill leaves either the old file or the new one, never a torn
one.  The result has mode ``0666 & ~umask`` (0644 under the usual umask 022), like a file
``open()`` creates, not the 0600 of :func:`tempfile.mkstemp`.
"""

from __future__ import annotations

import contextlib
import datetime
import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from balance_env.fileio import write_error

from .plain import dump_yaml, to_plain
from .safeload import write_vecnormalize_npz

__all__ = ["CONFIG_NAME", "SWEEP_NAME", "RUN_FILES", "to_plain", "dump_yaml", "atomic_write", "atomic_write_text",
           "save_model_atomic", "save_vecnormalize_atomic", "save_replay_buffer_atomic", "find_companion",
           "find_vecnormalize", "find_run_config", "zoo_params_dir", "run_files", "move_run_aside"]

CONFIG_NAME = "config.yml"
#: A seed sweep's manifest (``SWEEP/sweep.yml``, :mod:`balance_env.agents.sweep`).
SWEEP_NAME = "sweep.yml"
#: What train.py writes into a run folder (names or glob patterns); ``--force`` moves these aside.
RUN_FILES = (CONFIG_NAME, "result.yml", "final_model.zip", "vecnormalize.pkl", "vecnormalize.npz", "replay_buffer.pkl",
             "best_model.zip", "best_model_vecnormalize.pkl", "best_model_vecnormalize.npz", "best_model.yml",
             "checkpoints", "monitor",
             "tensorboard", "progress*.csv", "evaluations.npz", "eval_resume*", "training_curves.png")


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, write: Callable[[str], None]) -> Path:
    """Call ``write(tmp)`` on a temporary path next to ``path``, then rename it to ``path``
    (mode ``0666 & ~umask``).  On any error (or a KeyboardInterrupt) the temporary file is
    removed and ``path`` is untouched; an ``OSError`` (the disk full) is raised as a
    :class:`~balance_env.fileio.BalanceEnvWriteError` naming ``path`` and why."""
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
    except OSError as exc:
        raise write_error(path, exc) from exc
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            if os.path.exists(tmp):
                os.unlink(tmp)
        if isinstance(exc, OSError):
            raise write_error(path, exc) from exc
        raise
    return path


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_write`), fsynced."""
    def write(tmp):
        with open(tmp, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())

    return atomic_write(path, write)


def save_model_atomic(model, path: str | Path) -> Path:
    return atomic_write(path, model.save)


def save_vecnormalize_atomic(vecnormalize, path: str | Path) -> Path:
    """Save the statistics to ``path`` (SB3's pickle, ``.pkl``) and the same statistics
    as arrays beside it (``.npz``, :func:`balance_env.agents.safeload.write_vecnormalize_npz`),
    each atomically; returns ``path``."""
    path = Path(path)
    atomic_write(path, vecnormalize.save)
    write_vecnormalize_npz(vecnormalize, path.with_suffix(".npz"))
    return path


def save_replay_buffer_atomic(model, path: str | Path) -> Path:
    return atomic_write(path, model.save_replay_buffer)


_CKPT_RE = re.compile(r"^(?P<prefix>.+)_(?P<steps>\d+)_steps$")


def find_companion(model_path: str | Path, kind: str = "vecnormalize", ext: str = "pkl",
                   ) -> tuple[Path | None, list[Path]]:
    """The ``kind`` file (``vecnormalize`` or ``replay_buffer``) saved next to a model:
    ``<model>_<kind>.<ext>``, SB3's checkpoint name ``<prefix>_<kind>_<N>_steps.<ext>`` for
    ``<prefix>_<N>_steps.zip``, ``<kind>.<ext>`` in the same folder, or (a model rl-zoo3
    trained) ``vecnormalize.<ext>`` in its :func:`zoo_params_dir`.  Returns (the first that exists or None,
    the candidates tried)."""
    cands = _companion_candidates(model_path, kind, (ext,))
    for c in cands:
        if c.is_file():
            return c, cands
    return None, cands


def _companion_candidates(model_path, kind: str, exts: tuple[str, ...]) -> list[Path]:
    p = Path(model_path)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    names = [p.parent / f"{stem}_{kind}"]
    m = _CKPT_RE.match(stem)
    if m:
        names.append(p.parent / f"{m['prefix']}_{kind}_{m['steps']}_steps")
    names.append(p.parent / kind)
    zoo = zoo_params_dir(p)
    if kind == "vecnormalize" and zoo is not None:
        names.append(zoo / "vecnormalize")
    return [n.with_name(f"{n.name}.{e}") for n in names for e in exts]


def find_vecnormalize(model_path: str | Path) -> tuple[Path | None, list[Path]]:
    """The VecNormalize statistics saved with a model, as :func:`find_companion` finds
    them, the ``.npz`` (arrays) before the ``.pkl`` of the same name.  Returns (the first
    that exists or None, the candidates tried)."""
    cands = _companion_candidates(model_path, "vecnormalize", ("npz", "pkl"))
    for c in cands:
        if c.is_file():
            return c, cands
    return None, cands


def zoo_params_dir(model_path: str | Path) -> Path | None:
    """The folder where rl-zoo3 keeps a run's ``args.yml``, ``config.yml`` and
    ``vecnormalize.pkl``: ``<run>/<env name>/`` beside ``<run>/<env name>.zip`` (and the
    run's ``best_model.zip``, ``rl_model_<N>_steps.zip``).  None if there is none."""
    p = Path(model_path)
    stem = p.name[:-4] if p.name.endswith(".zip") else p.name
    if (p.parent / stem / "args.yml").is_file():
        return p.parent / stem
    found = sorted(d for d in p.parent.glob("*") if d.is_dir() and (d / "args.yml").is_file())
    return found[0] if len(found) == 1 else None


def find_run_config(model_path: str | Path) -> Path | None:
    """``config.yml`` of the run a model belongs to: in the model's folder or the one above
    (checkpoints live in ``RUN/checkpoints/``)."""
    d = Path(model_path).resolve().parent
    for folder in (d, d.parent):
        if (folder / CONFIG_NAME).is_file():
            return folder / CONFIG_NAME
    return None


def run_files(folder: str | Path) -> list[Path]:
    """The entries of ``folder`` that a train.py run writes (see :data:`RUN_FILES`)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    found: set[Path] = set()
    for pattern in RUN_FILES:
        found.update(folder.glob(pattern))
    return sorted(found)


def move_run_aside(folder: str | Path) -> Path | None:
    """Move the run files of ``folder`` into the new sibling folder
    ``<folder>.replaced-<YYYYmmdd-HHMMSS>`` (``--force``: the new run starts in a folder
    that holds none of the old run's models, checkpoints or logs; nothing is deleted).
    Returns the new folder, or None when there was nothing to move."""
    folder = Path(folder)
    entries = run_files(folder)
    if not entries:
        return None
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    dest = folder.with_name(f"{folder.name}.replaced-{stamp}")
    n = 1
    while dest.exists():
        n += 1
        dest = folder.with_name(f"{folder.name}.replaced-{stamp}-{n}")
    dest.mkdir(parents=True)
    for entry in entries:
        shutil.move(str(entry), str(dest / entry.name))
    return dest
