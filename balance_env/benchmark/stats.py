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

Across **scenario draws** (one scenario list per suite seed, ``evaluate.py
--suite-seeds``; ``docs/draws.md``), :func:`pooled_paired` pools the paired comparison
over the draws: Δ = (Σb − Σc) / Σn over every scenario of every draw, the exact
stratified McNemar test (strata: the draws and the levels within a draw; conditional
on each stratum's discordant count b_k + c_k, every b_k ~ Bin(b_k + c_k, 1/2)
independently under H0, so Σb ~ Bin(Σ(b + c), 1/2): the binomial test of Σb in
Σ(b + c)), and a hierarchical percentile bootstrap interval (draws resampled, then the
scenarios within each picked draw and level, and the agent seeds of a configuration
trained with several); :func:`summarize_draws` does it for every controller of a
suite's draws from their episode records, leaving out and flagging a draw whose records
are not complete.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.stats import binomtest

from ..errors import BalanceEnvValueError

__all__ = [
    "DEFAULT_REFERENCE", "BOOTSTRAP_RESAMPLES", "wilson_interval", "critical_level", "mcnemar_p",
    "paired_difference", "seed_aggregate", "seed_groups", "summarize", "pooled_paired", "summarize_draws",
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


def _check_bootstrap(resamples: Any, confidence: Any) -> None:
    if not (isinstance(resamples, int) and not isinstance(resamples, bool) and resamples >= 1):
        raise BalanceEnvValueError(f"resamples must be a positive integer, got {resamples!r}")
    if not (isinstance(confidence, (int, float)) and 0.0 < confidence < 1.0):
        raise BalanceEnvValueError(f"confidence must be in (0, 1), got {confidence!r}")


def _draw_arrays(falls_by_draw: Any, reference_by_draw: Any, strata_by_draw: Any):
    """Per draw: the falls ((n,) or (seeds, n)), the reference's (n,) and the strata's index groups."""
    def as_list(v: Any, what: str) -> list:
        if isinstance(v, (str, bytes, Mapping)) or not hasattr(v, "__len__"):
            raise BalanceEnvValueError(f"{what} must be a sequence with one entry per draw, got {type(v).__name__}")
        return list(v)

    xs_in, ys_in = as_list(falls_by_draw, "falls_by_draw"), as_list(reference_by_draw, "reference_by_draw")
    if not xs_in or len(xs_in) != len(ys_in):
        raise BalanceEnvValueError(f"falls_by_draw and reference_by_draw must give the same number of draws, at "
                                   f"least one; got {len(xs_in)} and {len(ys_in)}")
    strata = [None] * len(xs_in) if strata_by_draw is None else as_list(strata_by_draw, "strata_by_draw")
    if len(strata) != len(xs_in):
        raise BalanceEnvValueError(f"strata_by_draw must give one label list per draw ({len(xs_in)}), got "
                                   f"{len(strata)}")
    xs, ys, groups = [], [], []
    for k, (xk, yk, sk) in enumerate(zip(xs_in, ys_in, strata)):
        try:
            x, y = np.asarray(xk, dtype=bool), np.asarray(yk, dtype=bool)
        except (TypeError, ValueError) as exc:
            raise BalanceEnvValueError(f"draw {k}: the falls are not a rectangular array of booleans ({exc})") from exc
        if y.ndim != 1 or y.size == 0 or x.ndim not in (1, 2) or x.shape[-1] != y.size or x.size == 0:
            raise BalanceEnvValueError(f"draw {k}: falls must be (scenarios,) or (seeds, scenarios) and the "
                                       f"reference's (scenarios,), with at least one scenario; got shapes {x.shape} "
                                       f"and {y.shape}")
        if xs and x.shape[:-1] != xs[0].shape[:-1]:
            raise BalanceEnvValueError(f"draw {k}: falls of shape {x.shape}, draw 0 {xs[0].shape}: every draw must "
                                       "give one row per scenario, or the same number of seed rows")
        try:
            g = _strata_groups(sk, y.size)
        except BalanceEnvValueError as exc:
            raise BalanceEnvValueError(f"draw {k}: {exc}") from None
        xs.append(x)
        ys.append(y)
        groups.append(g)
    return xs, ys, groups


def pooled_paired(falls_by_draw: Any, reference_by_draw: Any, strata_by_draw: Any = None, *,
                  resamples: int = BOOTSTRAP_RESAMPLES, seed: int = 0, confidence: float = 0.95) -> dict:
    """The paired comparison of a controller with the reference pooled over scenario draws.

    ``falls_by_draw`` and ``reference_by_draw``: per draw, one boolean per scenario of
    that draw (scenarios in the same order in both; draws may differ in size);
    ``strata_by_draw`` (optional): per draw, one label per scenario (the push level).

    Returns ``n_draws`` (their number), ``n`` (Σn), ``delta`` ((Σb − Σc) / Σn: the fall-rate
    difference over every scenario of every draw), ``b``, ``c`` (summed over the draws),
    ``p`` (the exact stratified McNemar test, strata = draws × levels: conditional on
    the discordant count b_k + c_k of every stratum, under H0 each b_k ~ Bin(b_k + c_k,
    1/2) independently, so Σb ~ Bin(Σ(b + c), 1/2) and the test is
    :func:`mcnemar_p` of Σb and Σc), ``ci95`` (a hierarchical percentile bootstrap of
    ``delta``: per replicate the draws resampled with replacement, then the scenarios of
    each picked draw with replacement within its strata; ``resamples`` replicates from
    ``numpy.random.default_rng(seed)``, reproducible bit for bit) and ``per_draw``
    (:func:`paired_difference` of every draw, bootstrap seed ``seed``: each equals the
    draw's own summary).

    A configuration trained with several agent seeds: each draw's falls are a
    (seeds, scenarios) array, one row per seed (the same seeds in every draw).  Then
    ``delta`` is the mean over seeds of each seed's pooled Δ, ``per_seed`` each seed's
    pooled ``delta``, ``b``, ``c`` and stratified McNemar ``p``, ``per_draw``
    :func:`seed_aggregate` of every draw, ``ci95`` has the seeds as a third level (resampled
    once per replicate and shared by every draw, since every seed ran every draw, as the
    scenarios are shared by the seeds in :func:`seed_aggregate`), and ``p`` is the two-sided
    bootstrap p of ``delta = 0`` as in :func:`seed_aggregate`."""
    _check_bootstrap(resamples, confidence)
    xs, ys, groups = _draw_arrays(falls_by_draw, reference_by_draw, strata_by_draw)
    strata = [None] * len(xs) if strata_by_draw is None else list(strata_by_draw)
    n_draws, seeded = len(xs), xs[0].ndim == 2
    sizes = np.array([y.size for y in ys], dtype=np.int64)
    n = int(sizes.sum())
    d = [x.astype(np.int64) - (y.astype(np.int64)[None, :] if seeded else y.astype(np.int64)) for x, y in zip(xs, ys)]
    out: dict[str, Any] = {"n_draws": n_draws, "n": n}
    if seeded:
        n_seeds = xs[0].shape[0]
        per_seed = []
        for s in range(n_seeds):
            b = sum(int(np.sum(x[s] & ~y)) for x, y in zip(xs, ys))
            c = sum(int(np.sum(~x[s] & y)) for x, y in zip(xs, ys))
            per_seed.append({"delta": (b - c) / n, "b": b, "c": c, "p": mcnemar_p(b, c)})
        out.update(seeds=int(n_seeds), delta=float(np.mean([e["delta"] for e in per_seed])), per_seed=per_seed)
        out["per_draw"] = [seed_aggregate(x, y, sk, resamples=resamples, seed=seed, confidence=confidence)
                           for x, y, sk in zip(xs, ys, strata)]
    else:
        per = [paired_difference(x, y, sk, resamples=resamples, seed=seed, confidence=confidence)
               for x, y, sk in zip(xs, ys, strata)]
        b, c = sum(e["b"] for e in per), sum(e["c"] for e in per)
        out.update(delta=(b - c) / n, b=b, c=c, p=mcnemar_p(b, c))
        out["per_draw"] = per
    rng = np.random.default_rng(int(seed))
    reps = np.empty(resamples)
    for start in range(0, resamples, _CHUNK):
        m = min(_CHUNK, resamples - start)
        pick = rng.integers(0, n_draws, size=(m, n_draws))  # the draws of each replicate
        pick_seeds = rng.integers(0, xs[0].shape[0], size=(m, xs[0].shape[0])) if seeded else None
        total = np.zeros(m)
        for k in range(n_draws):
            rows = np.nonzero(pick == k)[0]  # the replicate of every slot where draw k was picked
            if rows.size == 0:
                continue
            cols = np.concatenate([g[rng.integers(0, g.size, size=(rows.size, g.size))] for g in groups[k]], axis=1)
            if seeded:  # the mean over the replicate's seeds of the sum over the slot's scenarios
                sums = d[k][pick_seeds[rows][:, :, None], cols[:, None, :]].sum(axis=2).mean(axis=1)
            else:
                sums = d[k][cols].sum(axis=1)
            total += np.bincount(rows, weights=sums, minlength=m)
        reps[start:start + m] = total / sizes[pick].sum(axis=1)
    alpha = (1.0 - confidence) / 2
    lo, hi = np.quantile(reps, [alpha, 1.0 - alpha])
    out["ci95"] = [float(lo), float(hi)]
    if seeded:
        tail = min(float(np.mean(reps <= 0.0)), float(np.mean(reps >= 0.0)))
        out["p"] = float(min(1.0, max(2.0 * tail, 1.0 / resamples)))
    return out


def _level(r: dict) -> float:
    return r["level"] if r["level"] is not None else -1.0


def _rate_entry(recs: Sequence[dict]) -> dict:
    n, k = len(recs), sum(bool(r["fallen"]) for r in recs)
    lo, hi = wilson_interval(k, n)
    return {"episodes": n, "falls": k, "fall_rate": k / n if n else None, "ci95": [lo, hi]}


def _draw_pairing(entry: dict, draws: Sequence[int]) -> dict:
    """:func:`pooled_paired`'s answer as ``{"draws": [per draw, with its suite seed], "pooled": ...}``."""
    pooled = {k: v for k, v in entry.items() if k != "per_draw"}
    return {"draws": [{"draw": s, **e} for s, e in zip(draws, entry["per_draw"])], "pooled": pooled}


def summarize_draws(records_by_draw: Mapping[int, Sequence[dict]], scenario_hashes: Mapping[int, str],
                    scenario_counts: Mapping[int, int], reference: str | None = DEFAULT_REFERENCE, *,
                    controllers: Sequence[str] | None = None, resamples: int = BOOTSTRAP_RESAMPLES,
                    seed: int = 0) -> dict:
    """Every controller's results on a suite's scenario draws, per draw and pooled.

    ``records_by_draw``: suite seed -> the episode records of that draw (the lines of its
    ``episodes.jsonl``), ``scenario_hashes`` / ``scenario_counts``: suite seed -> the
    draw's scenario-list hash and its number of scenarios; ``controllers``: those to pool
    (default: every one in the records, in order of appearance).

    A draw is **complete** when every controller has a record of every one of its
    scenarios; the pooled figures are over the complete draws only (``pooled_draws``),
    and every incomplete one is listed in ``incomplete`` (suite seed -> controller ->
    scenarios missing), never silently pooled.  Per controller: ``draws`` (per draw its
    episodes, falls, fall rate and Wilson interval, and ``complete``), ``pooled``
    (falls, episodes, fall rate and Wilson interval over the pooled draws) and, when
    ``reference`` is among the controllers, ``paired``: :func:`pooled_paired` against it
    (``{"draws": [...], "pooled": {n_draws, n, delta, b, c, p, ci95}}``, strata the push
    levels).  Configurations with several agent seeds (:func:`seed_groups`) get
    ``seed_groups`` entries with the seeds as the bootstrap's third level."""
    _check_bootstrap(resamples, 0.95)
    draws = list(records_by_draw)
    if not draws:
        raise BalanceEnvValueError("summarize_draws needs at least one draw")
    for what, m in (("scenario_hashes", scenario_hashes), ("scenario_counts", scenario_counts)):
        if set(m) != set(draws):
            raise BalanceEnvValueError(f"{what} must name the same draws as records_by_draw ({draws}), got "
                                       f"{sorted(m)}")
    by: dict[int, dict[str, dict[int, dict]]] = {}
    seen: dict[str, None] = {}
    for s in draws:
        h, per = scenario_hashes[s], {}
        for r in records_by_draw[s]:
            if r["scenario_hash"] != h:
                raise BalanceEnvValueError(f"draw {s}: a record of another scenario list "
                                           f"({str(r['scenario_hash'])[:12]} vs {h[:12]}); refusing to pool it")
            if not 0 <= r["index"] < int(scenario_counts[s]):
                raise BalanceEnvValueError(f"draw {s}: scenario index {r['index']} is not in the draw's list (0 to "
                                           f"{int(scenario_counts[s]) - 1})")
            if "critical_impulse" in r:
                raise BalanceEnvValueError(f"draw {s}: envelope records have no fall rate to pool")
            idx = per.setdefault(r["controller"], {})
            if r["index"] in idx:
                raise BalanceEnvValueError(f"draw {s}: controller {r['controller']!r}, index {r['index']} appears "
                                           "twice: an episode would be counted twice")
            idx[r["index"]] = r
            seen.setdefault(r["controller"], None)
        by[s] = per
    ctrls = list(seen) if controllers is None else list(controllers)
    incomplete: dict[str, dict[str, int]] = {}
    for s in draws:
        missing = {c: int(scenario_counts[s]) - len(by[s].get(c, {})) for c in ctrls}
        missing = {c: k for c, k in missing.items() if k}
        if missing:
            incomplete[str(s)] = missing
    pooled_draws = [s for s in draws if str(s) not in incomplete]
    out: dict[str, Any] = {"draws": draws, "pooled_draws": pooled_draws, "complete": not incomplete,
                           "incomplete": incomplete,
                           "scenario_hashes": {str(s): scenario_hashes[s] for s in draws},
                           "scenarios": {str(s): int(scenario_counts[s]) for s in draws}, "controllers": {}}
    for c in ctrls:
        rows = [{"draw": s, **_rate_entry(list(by[s].get(c, {}).values())), "complete": str(s) not in incomplete}
                for s in draws]
        pooled = [r for s in pooled_draws for r in by[s][c].values()]
        out["controllers"][c] = {"draws": rows, "pooled": _rate_entry(pooled)}
    if reference is None or reference not in ctrls or not pooled_draws:
        return out
    out["reference"] = reference
    out["bootstrap"] = {"resamples": resamples, "seed": seed, "confidence": 0.95,
                        "levels": ["draws", "scenarios (within push levels)", "agent seeds (seed groups)"]}
    order = {s: sorted(by[s][reference]) for s in pooled_draws}
    ref_falls = [[by[s][reference][i]["fallen"] for i in order[s]] for s in pooled_draws]
    strata = [[_level(by[s][reference][i]) for i in order[s]] for s in pooled_draws]
    for c in ctrls:
        if c != reference:
            falls = [[by[s][c][i]["fallen"] for i in order[s]] for s in pooled_draws]
            out["controllers"][c]["paired"] = _draw_pairing(
                pooled_paired(falls, ref_falls, strata, resamples=resamples, seed=seed), pooled_draws)
    groups = {b: m for b, m in seed_groups(ctrls).items() if reference not in m}
    if groups:
        out["seed_groups"] = {}
        for base, names in groups.items():
            falls = [[[by[s][c][i]["fallen"] for i in order[s]] for c in names] for s in pooled_draws]
            out["seed_groups"][base] = {"members": names, **_draw_pairing(
                pooled_paired(falls, ref_falls, strata, resamples=resamples, seed=seed), pooled_draws)}
    return out
