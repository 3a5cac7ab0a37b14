"""Statistics of benchmark results: fall rates with Wilson intervals, critical levels.

:func:`summarize` turns episode records (the lines of ``episodes.jsonl``) into one
summary per controller: for the level suites, per level the episodes, falls, fall rate
and its 95 % Wilson interval, and the critical level where the fall rate crosses 50 %;
for the envelope, the largest push survived per direction.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.stats import binomtest

from ..errors import BalanceEnvValueError

__all__ = ["wilson_interval", "critical_level", "summarize"]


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
    if levels:
        entry["critical_level"] = critical_level([r["level"] for r in rows], [r["fall_rate"] for r in rows])
    return entry


def summarize(records: list[dict], scenario_list_hash: str) -> dict:
    """Fall rates with Wilson intervals per controller and level, and critical levels.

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
    return out
