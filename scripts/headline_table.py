"""The learned layer's headline table, from an evaluate.py results folder: suites ×
{open loop, the pure method, the best analytic variant, each learned configuration},
falls out of n on the same scenarios, and for each configuration the seed aggregate of
the paired fall-rate difference against the pure method *and* against the analytic
controller it was trained on top of (mean over seeds, two-level bootstrap 95 % interval
over seeds and scenarios, its p; balance_env.benchmark.stats.seed_aggregate), with every
seed's own McNemar p against the pure method, and each seed's training budget (steps,
wall time over its resumed segments; balance_env.agents.curves.training_budget).

    python scripts/headline_table.py results/learned-v2 \\
        --config posture_offset=ppo:runs/walk_posture_offset:cog_jacobian_robust

``--config LABEL=BASE:OVER`` names a seed group (the controllers ``BASE/seed_<k>...`` or
``BASE_seed<k>``, as evaluate.py's ``seed_groups``) and the controller inside its env
(OVER, compared with as well).  The target of issue 13 is checked per suite: lower than
the pure method with aggregate p < 0.01.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from balance_env.agents.curves import training_budget  # noqa: E402
from balance_env.agents.loading import PRETRAINED_DIR  # noqa: E402

from balance_env.benchmark.stats import seed_aggregate, seed_groups  # noqa: E402

ANALYTIC = ("open_loop", "cog_jacobian", "cog_jacobian_robust")
PURE = "cog_jacobian"


def load(folder: Path) -> dict[str, dict[int, dict]]:
    by: dict[str, dict[int, dict]] = {}
    with open(folder / "episodes.jsonl") as f:
        for line in f:
            if line.strip():
                r = json.loads(line)
                by.setdefault(r["controller"], {})[int(r["index"])] = r
    return by


def _p(p: float) -> str:
    s = f"{p:.2g}" if p < 0.01 else f"{p:.2f}"
    return f"**{s}**" if p < 0.01 else s


def _d(e: dict) -> str:
    lo, hi = e["ci95"]
    return f"{e['delta']:+.2f} [{lo:+.2f}, {hi:+.2f}]"


def member_budget(member: str) -> dict | None:
    """Steps and wall time of the training run behind a controller spec ``ALGO:PATH``
    (a run folder, or a model file in one), or of a bundled agent (its ``selection.yml``);
    None when neither is found."""
    _, _, ref = member.partition(":")
    path = Path(ref)
    run = path.parent if path.suffix == ".zip" else path
    if (run / "progress.csv").is_file():
        return training_budget(run)
    bundled = PRETRAINED_DIR / ref / "selection.yml"
    if bundled.is_file():
        sel = yaml.safe_load(bundled.read_text())
        row = next((r for r in sel.get("seeds", []) if r.get("seed") == sel.get("chosen_seed")), None)
        if row and row.get("wall_time_s") is not None:
            return {"num_timesteps": row.get("num_timesteps"), "wall_time_s": row["wall_time_s"],
                    "segments": row.get("segments")}
    return None


def budget_line(label: str, members: list[str]) -> str:
    parts = []
    for m in members:
        b = member_budget(m)
        parts.append(f"{m}: " + ("?" if b is None or b["num_timesteps"] is None else
                                 f"{b['num_timesteps'] / 1e6:.2f}M steps, {b['wall_time_s'] / 3600:.1f} h"
                                 f" in {b['segments']} segment(s)"))
    return f"{label} training budget: " + "; ".join(parts)


def table(results: Path, suites: list[str], configs: list[tuple[str, str, str]]) -> tuple[str, dict]:
    head = ["suite", *ANALYTIC]
    for label, _, over in configs:
        head += [f"{label}: falls per seed", f"Δ vs {PURE} (seeds), p", f"Δ vs {over} (seeds), p",
                 f"per-seed p vs {PURE}"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    data: dict = {}
    for suite in suites:
        recs = load(results / suite)
        cells = [suite]
        for c in ANALYTIC:
            r = recs.get(c)
            cells.append(f"{sum(e['fallen'] for e in r.values())}/{len(r)}" if r else "–")
        data[suite] = {}
        groups = seed_groups(recs)
        for label, base, over in configs:
            members = groups.get(base)
            if not members or PURE not in recs or over not in recs:
                cells += ["–"] * 4
                continue
            common = sorted(set.intersection(*(set(recs[m]) for m in members), set(recs[PURE]), set(recs[over])))
            strata = [recs[PURE][i]["level"] if recs[PURE][i]["level"] is not None else -1.0 for i in common]
            falls = np.array([[recs[m][i]["fallen"] for i in common] for m in members])
            # seed_aggregate's per_seed entries are each seed's own McNemar comparison
            out = {ref: seed_aggregate(falls, [recs[ref][i]["fallen"] for i in common], strata, seed=0)
                   for ref in (PURE, over)}
            per_seed = out[PURE]["per_seed"]
            data[suite][label] = {"members": members, "n": len(common), "falls": falls.sum(axis=1).tolist(),
                                  "vs_pure": out[PURE], "vs_over": out[over],
                                  "target_met": out[PURE]["delta"] < 0 and out[PURE]["p"] < 0.01}
            cells += [" / ".join(str(int(k)) for k in falls.sum(axis=1)) + f" of {len(common)}",
                      f"{_d(out[PURE])}, p {_p(out[PURE]['p'])}", f"{_d(out[over])}, p {_p(out[over]['p'])}",
                      ", ".join(f"{e['b']}:{e['c']} {_p(e['p'])}" for e in per_seed)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n", data


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", type=Path, help="an evaluate.py --out folder")
    ap.add_argument("--suites", default="walk-model-push,walk-model-error,walk-model-error-oracle,walk-soft-servo")
    ap.add_argument("--config", action="append", required=True, metavar="LABEL=BASE:OVER")
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers here")
    args = ap.parse_args(argv)
    configs = []
    for c in args.config:
        label, sep, rest = c.partition("=")
        base, sep2, over = rest.rpartition(":")
        if not (sep and sep2 and label and base and over):
            raise SystemExit(f"--config {c!r}: expected LABEL=BASE:OVER, e.g. "
                             f"posture_offset=ppo:runs/walk_posture_offset:cog_jacobian_robust")
        configs.append((label, base, over))
    text, data = table(args.results, args.suites.split(","), configs)
    print(text)
    members_of: dict[str, list[str]] = {}
    for d in data.values():
        for label, entry in d.items():
            members_of.setdefault(label, entry["members"])
    for label, members in members_of.items():
        print(budget_line(label, members))
    for label, _, _ in configs:
        met = [s for s, d in data.items() if d.get(label, {}).get("target_met")]
        worse = [s for s, d in data.items() if label in d and d[label]["vs_pure"]["delta"] > 0
                 and d[label]["vs_pure"]["p"] < 0.01]
        print(f"{label}: lower than {PURE} with aggregate p < 0.01 in {len(met)} suite(s) "
              f"({', '.join(met) or 'none'}); significantly higher in {', '.join(worse) or 'none'}")
    if args.json is not None:
        args.json.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    main()
