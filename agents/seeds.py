"""Seed blocks of a training run: training envs, the held-out evaluation env and the
benchmark's suites never share a seed.

``--seed s`` (``0 <= s <= MAX_SEED``) owns the block ``s*1000 .. s*1000 + 999`` of each
range: training env ``rank`` is seeded ``1_000_000 + s*1000 + rank`` (in [1e6, 1e7)), the
evaluation env during training ``10_000_000 + s*1000`` (in [1e7, 1.9e7)); the benchmark's
suites use seeds below 1_000_000.  The model's own generators are seeded ``s``.
"""

from __future__ import annotations

import numpy as np

from balance_env.errors import BalanceEnvValueError

__all__ = ["TRAIN_SEED_BASE", "EVAL_SEED_BASE", "SEED_STRIDE", "MAX_SEED", "check_seed", "parse_seeds",
           "train_env_seed", "eval_env_seed"]

#: Training env ``rank`` of a run with ``--seed s`` is seeded ``TRAIN_SEED_BASE + s*1000 + rank``.
TRAIN_SEED_BASE = 1_000_000
#: Evaluation episodes during training start from ``EVAL_SEED_BASE + s*1000``.
EVAL_SEED_BASE = 10_000_000
SEED_STRIDE = 1000
#: Largest ``--seed``: keeps every training seed below ``EVAL_SEED_BASE``.
MAX_SEED = (EVAL_SEED_BASE - TRAIN_SEED_BASE) // SEED_STRIDE - 1


def check_seed(seed: int) -> int:
    """``seed`` as an int, or :class:`BalanceEnvValueError` naming it and the range."""
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= seed <= MAX_SEED:
        raise BalanceEnvValueError(f"seed must be an integer in [0, {MAX_SEED}], got {seed!r}")
    return int(seed)


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]`` (the ``--seeds`` of a sweep): comma-separated integers in
    ``[0, MAX_SEED]``, each once, at least one.  Anything else is a
    :class:`BalanceEnvValueError` naming the bad entry and what is allowed."""
    if not isinstance(text, str) or not text.strip():
        raise BalanceEnvValueError(f"--seeds must be comma-separated integers in [0, {MAX_SEED}] (e.g. 0,1,2), "
                                   f"got {text!r}")
    out: list[int] = []
    for part in text.split(","):
        item = part.strip()
        try:
            value = int(item, 10)
        except ValueError:
            raise BalanceEnvValueError(f"--seeds {text!r}: {item!r} is not an integer; expected comma-separated "
                                       f"integers in [0, {MAX_SEED}] (e.g. 0,1,2)") from None
        if not 0 <= value <= MAX_SEED:
            raise BalanceEnvValueError(f"--seeds {text!r}: seed {value} is outside [0, {MAX_SEED}]")
        if value in out:
            raise BalanceEnvValueError(f"--seeds {text!r}: seed {value} is given twice; each seed trains one run")
        out.append(value)
    return out


def train_env_seed(seed: int, rank: int) -> int:
    """Seed of training env ``rank``: in ``[1_000_000, 10_000_000)``, never an evaluation seed."""
    seed = check_seed(seed)
    if not 0 <= rank < SEED_STRIDE:
        raise BalanceEnvValueError(f"env rank must be in [0, {SEED_STRIDE}), got {rank}")
    return TRAIN_SEED_BASE + seed * SEED_STRIDE + rank


def eval_env_seed(seed: int, index: int = 0) -> int:
    """Seed of the held-out evaluation env of a run: in ``[10_000_000, 19_000_000)``."""
    seed = check_seed(seed)
    if not 0 <= index < SEED_STRIDE:
        raise BalanceEnvValueError(f"eval index must be in [0, {SEED_STRIDE}), got {index}")
    return EVAL_SEED_BASE + seed * SEED_STRIDE + index
