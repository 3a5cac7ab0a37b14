"""Training curves of a train.py run folder, as a PNG.

Reads RUN/progress.csv (SB3's CSV log, written next to the TensorBoard events) and
plots the mean episode return and length, the rollout fall rate (1 − success rate),
the mean COG error and the held-out evaluation fall rate when present.

    python scripts/plot_training.py RUN [--out RUN/training_curves.png]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from balance_env.plots import _plt, save_figure

PANELS = [
    ("rollout/ep_rew_mean", "mean episode return"),
    ("rollout/ep_len_mean", "mean episode length (steps)"),
    ("rollout/success_rate", "rollout fall rate", lambda v: 1.0 - v),
    ("rollout/com_error_mean", "mean COG error (m)"),
    ("eval/fall_rate", "eval fall rate (held-out seeds)"),
]


def read_progress(path: Path) -> dict[str, list[tuple[float, float]]]:
    out: dict[str, list[tuple[float, float]]] = {}
    with open(path) as f:
        for row in csv.DictReader(f):
            step = row.get("time/total_timesteps")
            if not step:
                continue
            for k, v in row.items():
                if v not in ("", None):
                    try:
                        out.setdefault(k, []).append((float(step), float(v)))
                    except ValueError:
                        pass
    return out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="a train.py run folder (holding progress.csv)")
    ap.add_argument("--out", type=Path, default=None, help="PNG path (default RUN/training_curves.png)")
    args = ap.parse_args(argv)
    src = args.run / "progress.csv"
    if not src.is_file():
        raise SystemExit(f"no progress.csv in {args.run}")
    data = read_progress(src)
    panels = [p for p in PANELS if p[0] in data]
    plt = _plt()
    fig, axes = plt.subplots(len(panels), 1, figsize=(6.5, 1.9 * len(panels)), sharex=True, squeeze=False)
    for ax, panel in zip(axes[:, 0], panels):
        key, label = panel[0], panel[1]
        f = panel[2] if len(panel) > 2 else (lambda v: v)
        xs, ys = zip(*data[key])
        ax.plot(xs, [f(y) for y in ys], marker="." if len(xs) < 30 else None)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("environment steps")
    fig.suptitle(args.run.name, fontsize=10)
    save_figure(fig, args.out or args.run / "training_curves.png")


if __name__ == "__main__":
    main()
