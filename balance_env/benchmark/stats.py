"""Statistics of benchmark results: fall rates with Wilson intervals, critical levels,
paired comparisons.

:func:`summarize` turns episode records (the lines of ``episodes.jsonl``) into one
summary per controller: for the level suites, per level the episodes, falls, fall rate
and its 95 % Wilson interval, and the critical level where the fall rate first crosses
50 % on that grid of levels (each level's pushes at random times and directions: a
fall-rate grid, not a bisection, since survival is not monotone in the impulse); for
the envelope, the largest push survived per direction (a picture only).

Every controller runs the same scenarios, so controllers are compared **paired**
(:func:`paired_difference`): against a reference controller (``cog_jacobian`` by
default), per level and pooled over the levels, the fall-rate difference
Δ = rate(controller) − rate(reference) with a paired bootstrap interval (scenarios
resampled with replacement, within each level when pooled, a fixed seed: the interval
is reproducible bit for bit) and the exact McNemar test: of the discordant scenarios
(one falls, the other does not), ``b`` where only the controller falls and ``c`` where
only the reference falls; p = the two-sided binomial test of b in b + c at 1/2
(``scipy.stats.binomtest``; p = 1 with no discordant scenario).
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np
from scipy.stats import binomtest

from ..errors import BalanceEnvValueError

__all__ = [
    "DEFAULT_REFERENCE", "BOOTSTRAP_RESAMPLES", "wilson_interval", "critical_level", "mcnemar_p",
    "paired_difference", "seed_aggregate", "seed_groups", "summarize",
]

#: The controller every other one is compared with, unless told otherwise.
DEFAULT_REFERENCE = "cog_jacobian"
#: Bootstrap resamples of a paired interval.
BOOTSTRAP_RESAMPLES = 10_000
_CHUNK = 1000  # resamples drawn at a time (bounds the index array's memory)


def wilson_interval(falls: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a fall rate (scipy's ``binomtest``)."""
    if n == 0:
        return (0.0, 1.0)
    ci = binomtest(int(falls), int(n)).proportion_ci(confidence_level=confidence, method="wilson")
    return float(ci.low), float(ci.high)


def critical_level(levels: list[float], rates: list[float], threshold: float = 0.5) -> float | None:
    """The level at which the fall rate first crosses ``threshold`` (linear
    interpolation between the levels); ``None`` if it never does, the first level if
    it is already above there."""
    pairs = sorted(zip(levels, rates))
    if not pairs:
        return None
    if pairs[0][1] >= threshold:
        return float(pairs[0][0])
    for (l0, r0), (l1, r1) in zip(pairs, pairs[1:]):
        if r0 < threshold <= r1:
            return float(l0 + (threshold - r0) * (l1 - l0) / (r1 - r0))
    return None


def mcnemar_p(b: int, c: int) -> float:
    """Exact (binomial) McNemar p-value, two-sided, of ``b`` and ``c`` discordant pairs;
    1.0 when there are none."""
    b, c = int(b), int(c)
    if b < 0 or c < 0:
        raise BalanceEnvValueError(f"discordant counts must be >= 0, got b={b}, c={c}")
    if b + c == 0:
        return 1.0
    return float(binomtest(b, b + c, 0.5).pvalue)


def _strata_groups(strata: Any, n: int) -> list[np.ndarray]:
    """The scenario indices of each stratum (one stratum if ``strata`` is None)."""
    labels = np.zeros(n, dtype=np.int64) if strata is None else np.unique(np.asarray(strata), return_inverse=True)[1]
    if labels.shape != (n,):
        raise BalanceEnvValueError(f"strata must give one label per scenario ({n}), got shape {labels.shape}")
    return [np.flatnonzero(labels == g) for g in range(int(labels.max()) + 1)]


def paired_difference(falls: Any, reference_falls: Any, strata: Any = None, *,
                      resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0, confidence: float = 0.95) -> dict:
    """The paired comparison of two controllers on the same scenarios.

    ``falls`` and ``reference_falls``: one boolean per scenario, in the same scenario
    order; ``strata`` (optional, one label per scenario, e.g. the push level): the
    bootstrap resamples within each stratum, keeping the design's count per level.
    Returns ``n``, ``delta`` (fall rate minus the reference's), ``ci95`` (the
    percentile bootstrap interval of delta at ``confidence``, ``resamples`` resamples
    drawn by ``numpy.random.default_rng(seed)``), ``b`` (only this one falls), ``c``
    (only the reference falls) and ``p`` (:func:`mcnemar_p`)."""
    x = np.asarray(falls, dtype=bool)
    y = np.asarray(reference_falls, dtype=bool)
    if x.ndim != 1 or x.shape != y.shape:
        raise BalanceEnvValueError(f"paired fall lists must be 1-D and of one length, got shapes {x.shape} and "
                                   f"{y.shape}")
    if not (isinstance(resamples, int) and resamples >= 1):
        raise BalanceEnvValueError(f"resamples must be a positive integer, got {resamples!r}")
    if not 0.0 < confidence < 1.0:
        raise BalanceEnvValueError(f"confidence must be in (0, 1), got {confidence!r}")
    n = int(x.size)
    b, c = int(np.sum(x & ~y)), int(np.sum(~x & y))
    out: dict[str, Any] = {"n": n, "delta": (b - c) / n if n else 0.0, "b": b, "c": c, "p": mcnemar_p(b, c)}
    if n == 0:
        out["ci95"] = [0.0, 0.0]
        return out
    d = x.astype(np.int64) - y.astype(np.int64)
    groups = _strata_groups(strata, n)
    rng = np.random.default_rng(int(seed))
    sums = np.empty(resamples, dtype=np.int64)
    for start in range(0, resamples, _CHUNK):
        m = min(_CHUNK, resamples - start)
        total = np.zeros(m, dtype=np.int64)
        for g in groups:
            pick = g[rng.integers(0, g.size, size=(m, g.size))]
            total += d[pick].sum(axis=1)
        sums[start:start + m] = total
    alpha = (1.0 - confidence) / 2
    lo, hi = np.quantile(sums / n, [alpha, 1.0 - alpha])
    out["ci95"] = [float(lo), float(hi)]
    return out


def seed_aggregate(falls_by_seed: Any, reference_falls: Any, strata: Any = None, *,
                   resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0, confidence: float = 0.95) -> dict:
    """The paired comparison of a *configuration* trained with several seeds with a
    reference, on the same scenarios.

    ``falls_by_seed``: (S, n) booleans, one row per training seed, scenarios in the
    reference's order.  Returns ``seeds`` (S), ``n``, ``delta`` (the mean over seeds of
    each seed's fall rate minus the reference's), ``per_seed`` (each seed's delta and
    McNemar ``p``), ``ci95`` (a two-level percentile bootstrap: the seeds resampled with
    replacement, and the scenarios, within ``strata``, resampled once per replicate and
    shared by every seed, since all seeds ran the same scenarios) and ``p`` (two-sided
    bootstrap p of ``delta = 0``: twice the smaller tail share of the replicates,
    at least ``1 / resamples``).  Variation between seeds widens the interval, so a
    configuration whose seeds disagree is not called better on its best seed."""
    x = np.asarray(falls_by_seed, dtype=bool)
    y = np.asarray(reference_falls, dtype=bool)
    if x.ndim != 2 or x.shape[1] != y.shape[0] or y.ndim != 1 or x.shape[0] < 1:
        raise BalanceEnvValueError(f"falls_by_seed must be (seeds, scenarios) and reference_falls (scenarios,), "
                                   f"got shapes {x.shape} and {y.shape}")
    if not (isinstance(resamples, int) and resamples >= 1):
        raise BalanceEnvValueError(f"resamples must be a positive integer, got {resamples!r}")
    n_seeds, n = x.shape
    per_seed = [paired_difference(row, y, strata, resamples=1, seed=seed) for row in x]
    out: dict[str, Any] = {"seeds": int(n_seeds), "n": int(n),
                           "delta": float(np.mean([e["delta"] for e in per_seed])) if n else 0.0,
                           "per_seed": [{"delta": e["delta"], "b": e["b"], "c": e["c"], "p": e["p"]}
                                        for e in per_seed]}
    if n == 0:
        out.update(ci95=[0.0, 0.0], p=1.0)
        return out
    d = x.astype(np.int64) - y.astype(np.int64)[None, :]
    groups = _strata_groups(strata, n)
    rng = np.random.default_rng(int(seed))
    means = np.empty(resamples)
    for start in range(0, resamples, _CHUNK):
        m = min(_CHUNK, resamples - start)
        pick_seeds = rng.integers(0, n_seeds, size=(m, n_seeds))
        cols = np.concatenate([g[rng.integers(0, g.size, size=(m, g.size))] for g in groups], axis=1)  # (m, n)
        # replicate r: mean over its resampled seeds of the mean over its resampled scenarios
        per = d[pick_seeds[:, :, None], cols[:, None, :]].mean(axis=2)  # (m, n_seeds)
        means[start:start + m] = per.mean(axis=1)
    alpha = (1.0 - confidence) / 2
    lo, hi = np.quantile(means, [alpha, 1.0 - alpha])
    tail = min(float(np.mean(means <= 0.0)), float(np.mean(means >= 0.0)))
    out["ci95"] = [float(lo), float(hi)]
    out["p"] = float(min(1.0, max(2.0 * tail, 1.0 / resamples)))
    return out


def _paired_entry(recs: list[dict], ref: list[dict], resamples: int, seed: int) -> dict:
    """Per level and pooled paired comparison on the scenarios both controllers ran."""
    ref_by = {r["index"]: r for r in ref}
    common = [r for r in recs if r["index"] in ref_by]
    levels = sorted({r["level"] for r in common if r["level"] is not None})
    rows = []
    for k, lv in enumerate(levels):
        sel = [r for r in common if r["level"] == lv]
        rows.append({"level": lv, **paired_difference([r["fallen"] for r in sel],
                                                      [ref_by[r["index"]]["fallen"] for r in sel],
                                                      resamples=resamples, seed=seed + 1 + k)})
    pooled = paired_difference([r["fallen"] for r in common], [ref_by[r["index"]]["fallen"] for r in common],
                               [r["level"] if r["level"] is not None else -1.0 for r in common],
                               resamples=resamples, seed=seed)
    return {"levels": rows, "pooled": pooled}


def _envelope_entry(recs: list[dict]) -> dict:
    entry = {}
    for pattern in sorted({r["pattern"] for r in recs}):
        sel = [r for r in recs if r["pattern"] == pattern]
        entry[pattern] = {"directions": [r["direction"] for r in sel],
                          "critical_impulse": [r["critical_impulse"] for r in sel],
                          "min": min(r["critical_impulse"] for r in sel),
                          "mean": float(np.mean([r["critical_impulse"] for r in sel]))}
    return entry


def _levels_entry(recs: list[dict]) -> dict:
    entry: dict[str, Any] = {}
    levels = sorted({r["level"] for r in recs if r["level"] is not None})
    groups = [(lv, [r for r in recs if r["level"] == lv]) for lv in levels] or [(None, recs)]
    rows = []
    for lv, sel in groups:
        n, k = len(sel), sum(r["fallen"] for r in sel)
        lo, hi = wilson_interval(k, n)
        impulses = [sum(math.hypot(*p["impulse"][:2]) for p in r["pushes"]) for r in sel if r["pushes"]]
        rows.append({"level": lv, "episodes": n, "falls": k, "fall_rate": k / n, "ci95": [lo, hi],
                     "mean_impulse": float(np.mean(impulses)) if impulses else None,
                     "mean_max_com_error": float(np.mean([r["max_com_error"] for r in sel]))})
    entry["levels"] = rows
    n, k = len(recs), sum(r["fallen"] for r in recs)
    lo, hi = wilson_interval(k, n)
    entry["pooled"] = {"episodes": n, "falls": k, "fall_rate": k / n, "ci95": [lo, hi]}
    if levels:
        entry["critical_level"] = critical_level([r["level"] for r in rows], [r["fall_rate"] for r in rows])
    return entry


# NAME_seed<k> (a bundled agent), or a sweep's RUN/seed_<k>[/model.zip] (train.py --seeds)
_SEED_SUFFIX = re.compile(r"^(?P<base>.+?)[_/]seed_?(?P<seed>\d+)(?:/[^/]+\.zip)?/?$")


def seed_groups(controllers) -> dict[str, list[str]]:
    """The controllers that are seeds of one configuration: names ending in
    ``_seed<k>`` (e.g. ``ppo:walk_joint_offset_seed1``), or the run folders of one seed
    sweep (``ppo:runs/walk_jo/seed_1`` or ``.../seed_1/final_model.zip``), grouped by the
    rest of the name, for groups of at least two seeds."""
    groups: dict[str, list[str]] = {}
    for c in controllers:
        m = _SEED_SUFFIX.match(c)
        if m:
            groups.setdefault(m["base"], []).append(c)
    return {b: sorted(v, key=lambda c: int(_SEED_SUFFIX.match(c)["seed"])) for b, v in groups.items() if len(v) >= 2}


def _seed_group_entry(members: list[list[dict]], ref: list[dict], resamples: int, seed: int) -> dict:
    common = sorted(set.intersection(*({r["index"] for r in recs} for recs in members)) & {r["index"] for r in ref})
    by = [{r["index"]: r for r in recs} for recs in members]
    ref_by = {r["index"]: r for r in ref}
    falls = [[b[i]["fallen"] for i in common] for b in by]
    strata = [ref_by[i]["level"] if ref_by[i]["level"] is not None else -1.0 for i in common]
    return seed_aggregate(falls, [ref_by[i]["fallen"] for i in common], strata, resamples=resamples, seed=seed)


def summarize(records: list[dict], scenario_list_hash: str, reference: str | None = DEFAULT_REFERENCE, *,
              resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0) -> dict:
    """Fall rates with Wilson intervals per controller and level (and pooled), critical
    levels, and, when ``reference`` is among the controllers of a level suite, every
    controller's paired comparison with it (``"paired"``: per level and pooled, see
    :func:`paired_difference`; bootstrap seed ``seed``, ``seed + 1 + k`` for the k-th level).

    Refuses records from another scenario list (a different hash) and records that
    repeat a (controller, scenario index) pair: no episode is counted twice."""
    bad = {r["scenario_hash"] for r in records if r["scenario_hash"] != scenario_list_hash}
    if bad:
        raise BalanceEnvValueError(f"results from different scenario lists cannot be compared: {sorted(bad)} vs "
                                   f"{scenario_list_hash}")
    keys = [(r["controller"], r["index"]) for r in records]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise BalanceEnvValueError(f"records repeat (controller, index) pairs {dup[:5]}: an episode would be "
                                   "counted twice")
    out: dict[str, Any] = {"scenario_hash": scenario_list_hash, "controllers": {}}
    by_ctrl: dict[str, list[dict]] = {}
    for r in sorted(records, key=lambda r: (r["controller"], r["index"])):
        by_ctrl.setdefault(r["controller"], []).append(r)
    for ctrl, recs in by_ctrl.items():
        out["controllers"][ctrl] = _envelope_entry(recs) if "critical_impulse" in recs[0] else _levels_entry(recs)
    ref = by_ctrl.get(reference) if reference is not None else None
    if ref is not None and "critical_impulse" not in ref[0]:
        out["reference"] = reference
        out["bootstrap"] = {"resamples": resamples, "seed": seed, "confidence": 0.95}
        for ctrl, recs in by_ctrl.items():
            if ctrl != reference:
                out["controllers"][ctrl]["paired"] = _paired_entry(recs, ref, resamples, seed)
        groups = seed_groups(by_ctrl)
        if groups:
            out["seed_groups"] = {base: {"members": names, **_seed_group_entry([by_ctrl[c] for c in names], ref,
                                                                                resamples, seed)}
                                  for base, names in groups.items()}
    return out
