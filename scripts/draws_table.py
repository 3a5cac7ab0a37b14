"""A pooled claim table from an ``evaluate.py --suite-seeds`` output folder (issue 23).

For every suite folder under OUT with draws, re-pools the draws' episode records
(``balance_env.benchmark.stats.summarize_draws``, the same computation as ``pooled.json``)
against each ``--reference`` given, and prints one Markdown table per reference: per
suite and controller the pooled fall rate, the pooled paired Δ with its hierarchical
bootstrap 95 % interval, and the exact stratified McNemar p (Σb:Σc); ``--json`` writes
the numbers.  Nothing is rerun.  Usage::

    python scripts/draws_table.py results/reporting --reference open_loop,cog_jacobian \\
        [--controllers open_loop,cog_jacobian,cog_jacobian_robust,cog_jacobian_compliant] [--json docs/x.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from balance_env.benchmark.stats import summarize_draws
from balance_env.benchmark.store import read_records
from balance_env.benchmark.suites import Scenario
from balance_env.fileio import atomic_write


def load_draws(suite_dir: Path) -> tuple[dict, dict, dict]:
    records, hashes, counts = {}, {}, {}
    for d in sorted(suite_dir.glob("seed-*")):
        seed = int(d.name.removeprefix("seed-"))
        man = json.loads((d / "manifest.json").read_text())
        scenarios = [Scenario.from_dict(s) for s in man["scenarios"]]
        records[seed] = read_records(d / "episodes.jsonl", scenarios, man["scenario_hash"])[0]
        hashes[seed], counts[seed] = man["scenario_hash"], len(scenarios)
    return records, hashes, counts


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("--reference", default="open_loop")
    ap.add_argument("--controllers", default=None)
    ap.add_argument("--json", type=Path, default=None)
    a = ap.parse_args()
    # the suites whose draws have all run (evaluate writes pooled.json after the last draw)
    suites = sorted(p for p in a.out.iterdir() if p.is_dir() and (p / "pooled.json").is_file())
    data: dict = {}
    for ref in a.reference.split(","):
        print(f"\n#### against {ref} (pooled over the draws; Δ [hierarchical bootstrap 95 %]; stratified McNemar p, "
              f"Σb:Σc)\n")
        rows, ctrls = [], None
        for sd in suites:
            records, hashes, counts = load_draws(sd)
            names = a.controllers.split(",") if a.controllers else None
            summ = summarize_draws(records, hashes, counts, ref, controllers=names)
            ctrls = ctrls or list(summ["controllers"])
            cells = []
            for c in ctrls:
                e = summ["controllers"][c]
                pooled = e["pooled"]
                cell = f"{pooled['falls']}/{pooled['episodes']}"
                if "paired" in e:
                    p = e["paired"]["pooled"]
                    cell += f"; Δ {p['delta']:+.3f} [{p['ci95'][0]:+.3f}, {p['ci95'][1]:+.3f}], p {p['p']:.2g} " \
                            f"({p['b']}:{p['c']})"
                    data.setdefault(ref, {}).setdefault(sd.name, {})[c] = {
                        "falls": pooled["falls"], "n": pooled["episodes"], **{k: p[k] for k in
                                                                               ("delta", "ci95", "p", "b", "c")}}
                else:
                    cell += " (ref.)"
                cells.append(cell)
            draws = ",".join(str(s) for s in summ.get("pooled_draws", records))
            rows.append(f"| {sd.name} | {draws} | " + " | ".join(cells) + " |")
        print("| suite | draws | " + " | ".join(ctrls) + " |")
        print("|---|---|" + "---|" * len(ctrls))
        print("\n".join(rows))
    if a.json is not None:
        atomic_write(a.json, json.dumps(data, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
