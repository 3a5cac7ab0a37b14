"""Training curves of a train.py run folder, as a PNG.

Reads RUN/progress.csv (SB3's CSV log, written next to the TensorBoard events, with the
segments of resumed runs merged: balance_env.agents.curves) and
plots the mean episode return and length, the rollout fall rate (1 − success rate),
the mean COG error and the held-out evaluation fall rate when present.

    python scripts/plot_training.py RUN [--out RUN/training_curves.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from balance_env.agents.curves import progress_segments, read_progress

from balance_env.plots import _plt, save_figure

PANELS = [
    ("rollout/ep_rew_mean", "mean episode return"),
    ("rollout/ep_len_mean", "mean episode length (steps)"),
    ("rollout/success_rate", "rollout fall rate", lambda v: 1.0 - v),
    ("rollout/com_error_mean", "mean COG error (m)"),
    ("eval/fall_rate", "eval fall rate (held-out seeds)"),
]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", type=Path, help="a train.py run folder (holding progress.csv)")
    ap.add_argument("--out", type=Path, default=None, help="PNG path (default RUN/training_curves.png)")
    args = ap.parse_args(argv)
    if not progress_segments(args.run):
        raise SystemExit(f"no progress.csv in {args.run}")
    data = read_progress(args.run)  # resumed segments (progress_resume<k>.csv) merged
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
