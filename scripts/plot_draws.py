"""The headline picture: pooled fall rates per suite and controller over the draws of an
``evaluate.py --suite-seeds`` folder (issue 23), with the Wilson 95 % intervals.

Reads every ``OUT/<suite>/pooled.json`` and draws one group of bars per suite.  Usage::

    python scripts/plot_draws.py results/reporting docs/reporting_fall_rates.png \\
        [--controllers open_loop,cog_jacobian,cog_jacobian_robust,cog_jacobian_compliant]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", type=Path)
    ap.add_argument("png", type=Path)
    ap.add_argument("--controllers", default=None)
    a = ap.parse_args()
    pooled = {p.parent.name: json.loads(p.read_text()) for p in sorted(a.out.glob("*/pooled.json"))}
    if not pooled:
        raise SystemExit(f"no */pooled.json under {a.out}")
    first = next(iter(pooled.values()))
    ctrls = a.controllers.split(",") if a.controllers else list(first["controllers"])
    suites = list(pooled)
    width = 0.8 / len(ctrls)
    fig, ax = plt.subplots(figsize=(11, 4.2))
    x = np.arange(len(suites))
    for k, c in enumerate(ctrls):
        rate = np.array([pooled[s]["controllers"][c]["pooled"]["fall_rate"] for s in suites])
        ci = np.array([pooled[s]["controllers"][c]["pooled"]["ci95"] for s in suites])
        ax.bar(x + (k - (len(ctrls) - 1) / 2) * width, rate, width, label=c,
               yerr=np.abs(ci.T - rate), capsize=2, error_kw={"lw": 0.8})
    draws = ", ".join(str(d) for d in first.get("pooled_draws", []))
    n = first["controllers"][ctrls[0]]["pooled"]["episodes"]
    ax.set_xticks(x, suites, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("fall rate (pooled, Wilson 95 %)")
    ax.set_title(f"HOAP-1, estimated sensing (oracle: the -oracle suites); {n} scenarios a suite over draws {draws}",
                 fontsize=9)
    ax.set_ylim(0, 1)
    ax.legend(fontsize=8, ncols=len(ctrls), loc="upper left")
    fig.tight_layout()
    a.png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(a.png, dpi=110)
    print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
