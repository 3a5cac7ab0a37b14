"""Plots of benchmark summaries (matplotlib, Agg backend, atomic PNG writes)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .benchmark.report import display_name
from .benchmark.suites import level_unit
from .fileio import atomic_file

__all__ = ["plot_fall_rates", "plot_envelope", "save_figure", "short_name"]


def short_name(controller: str) -> str:
    """``ppo:agents/pretrained/NAME/model.zip`` -> ``ppo:NAME``; names stay as they are
    (the tables' :func:`balance_env.benchmark.report.display_name`)."""
    return display_name(controller)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: Path) -> None:
    """Save a figure atomically (temp file in the same folder, then rename)."""
    path = Path(path)
    with atomic_file(path, "wb") as f:
        fig.savefig(f, format=path.suffix.lstrip(".") or "png", dpi=110, bbox_inches="tight")


def _bars(ax, summary: dict) -> None:
    names = list(summary["controllers"])
    rows = [summary["controllers"][c].get("pooled") or summary["controllers"][c]["levels"][0] for c in names]
    y = np.array([r["fall_rate"] for r in rows])
    err = [y - np.array([r["ci95"][0] for r in rows]), np.array([r["ci95"][1] for r in rows]) - y]
    ax.bar(range(len(names)), y, yerr=err, capsize=3, color="0.6")
    ax.set_xticks(range(len(names)), [short_name(c) for c in names], rotation=30, ha="right", fontsize=8)
    ax.set_ylabel("fall rate (95 % Wilson interval)")
    ax.set_ylim(0.0, 1.03)


def plot_fall_rates(summary: dict, path: Path) -> None:
    """Fall rate (with 95 % Wilson intervals) against push level, one line per controller."""
    plt = _plt()
    suite = summary.get("suite", "")
    unit = {"× J_cap": "push / J_cap", "N·s": "push impulse (N·s)", "N": "sustained push force (N)",
            "°": "final floor tilt (°)"}.get(level_unit(suite), "")
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    levels = sorted({r["level"] for e in summary["controllers"].values() for r in e.get("levels", [])
                     if r["level"] is not None})
    if not levels:  # a suite without push levels: one bar per controller
        _bars(ax, summary)
        ax.set_title(f"{suite}: fall rate per controller")
        save_figure(fig, path)
        plt.close(fig)
        return
    step = min(np.diff(levels)) if len(levels) > 1 else 1.0
    n = len(summary["controllers"])
    for k, (ctrl, e) in enumerate(summary["controllers"].items()):
        rows = [r for r in e.get("levels", []) if r["level"] is not None]
        if not rows:
            continue
        x = np.array([r["level"] for r in rows]) + 0.06 * step * (k - (n - 1) / 2)
        y = np.array([r["fall_rate"] for r in rows])
        lo = y - np.array([r["ci95"][0] for r in rows])
        hi = np.array([r["ci95"][1] for r in rows]) - y
        ax.errorbar(x, y, yerr=[lo, hi], marker="o", capsize=3, label=short_name(ctrl))
    ax.axhline(0.5, color="0.6", lw=0.8, ls="--")
    ax.set_xlabel(unit)
    ax.set_ylabel("fall rate (95 % Wilson interval)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(f"{suite}: fall rate per controller")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, path)
    plt.close(fig)


def plot_envelope(summary: dict, path: Path) -> None:
    """Largest survived impulse per direction, polar, standing and walking side by side."""
    plt = _plt()
    patterns = sorted({p for e in summary["controllers"].values() for p in e})
    fig, axes = plt.subplots(1, len(patterns), subplot_kw={"projection": "polar"},
                             figsize=(5.2 * len(patterns), 4.6), squeeze=False)
    for ax, pattern in zip(axes[0], patterns):
        for ctrl, e in summary["controllers"].items():
            if pattern not in e:
                continue
            d = np.array(e[pattern]["directions"])
            j = np.array(e[pattern]["critical_impulse"])
            order = np.argsort(d)
            d, j = np.append(d[order], d[order][0] + 2 * np.pi), np.append(j[order], j[order][0])
            ax.plot(d, j, marker="o", ms=3, label=short_name(ctrl))
        ax.set_title(f"{pattern}: largest push survived (N·s)\n0° = forward, 90° = left", fontsize=10)
        ax.legend(fontsize=7, loc="lower left", bbox_to_anchor=(-0.15, -0.18))
    save_figure(fig, path)
    plt.close(fig)
