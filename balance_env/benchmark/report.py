"""The printed / Markdown form of a benchmark summary.

:func:`markdown_table` is the table alone (``summary.md`` and the README hold it);
:func:`legend` says how to read it.  Agents are shown by name (``ppo:NAME``, the run
folder's name), not by path: :func:`display_name`.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["display_name", "markdown_table", "legend", "report"]


def display_name(controller: str) -> str:
    """``ppo:path/to/NAME/model.zip`` -> ``ppo:NAME`` (``ppo:path/to/x.zip`` ->
    ``ppo:x``); named controllers and ``ALGO:NAME`` stay as they are."""
    algo, sep, path = controller.partition(":")
    if not sep:
        return controller
    p = Path(path)
    return f"{algo}:{p.parent.name if p.name == 'model.zip' and p.parent.name else p.stem}"


def _names(controllers) -> dict[str, str]:
    """Display names, falling back to the full id where two would coincide."""
    short = {c: display_name(c) for c in controllers}
    counts: dict[str, int] = {}
    for s in short.values():
        counts[s] = counts.get(s, 0) + 1
    return {c: (s if counts[s] == 1 else c) for c, s in short.items()}


def markdown_table(summary: dict, suite: str) -> str:
    """The summary as a Markdown table (fall rate with its 95 % Wilson interval)."""
    ctrls = summary["controllers"]
    names = _names(ctrls)
    if suite == "envelope":
        lines = ["| controller | pattern | min critical impulse (N·s) | mean (N·s) |", "|---|---|---|---|"]
        for c, e in ctrls.items():
            for pattern, v in e.items():
                lines.append(f"| {names[c]} | {pattern} | {v['min']:.2f} | {v['mean']:.2f} |")
        return "\n".join(lines)
    levels = sorted({row["level"] for e in ctrls.values() for row in e["levels"]}, key=lambda x: (x is None, x))
    unit = "× J_cap" if suite.startswith("stand") else "N·s"
    head = "| controller | " + " | ".join("all" if lv is None else f"{lv:g} {unit}" for lv in levels)
    if any(lv is not None for lv in levels):
        head += f" | critical ({unit}) |"
    else:
        head += " |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for c, e in ctrls.items():
        by = {row["level"]: row for row in e["levels"]}
        cells = []
        for lv in levels:
            row = by.get(lv)
            cells.append("–" if row is None else
                         f"{row['fall_rate']:.2f} [{row['ci95'][0]:.2f}, {row['ci95'][1]:.2f}] (n={row['episodes']})")
        line = f"| {names[c]} | " + " | ".join(cells)
        if any(lv is not None for lv in levels):
            crit = e.get("critical_level")
            line += f" | {'> max' if crit is None else f'{crit:.2f}'} |"
        else:
            line += " |"
        lines.append(line)
    return "\n".join(lines)


def legend(suite: str, folder: Path | str | None = None, plots: bool = True) -> str:
    """How to read :func:`markdown_table` of ``suite`` (and where its files are)."""
    if suite == "envelope":
        text = ("Cells: the largest single push survived (N·s), by bisection to 0.05 N·s, over 16 push "
                "directions: their minimum and mean.")
    else:
        unit = ("multiples of J_cap, the capture impulse of the push's direction" if suite.startswith("stand")
                else "push impulse in N·s")
        text = (f"Cells: fall rate [95 % Wilson interval] (n = episodes) per push level ({unit}). "
                "critical: the level where the fall rate crosses 50 % (linear interpolation between levels; "
                "'> max': never).")
    if folder is not None:
        text += (f" Files: {folder}/ (manifest.json, episodes.jsonl, summary.json, summary.md"
                 f"{('' if not plots else ', envelope.png' if suite == 'envelope' else ', fall_rate.png')}).")
    return text


def report(summary: dict, suite: str, seed: int, scenario_list_hash: str, folder: Path | str | None = None,
           plots: bool = True) -> str:
    """The heading, legend and table of one suite, as printed and written to ``summary.md``."""
    return (f"### {suite} (seed {seed}, scenario hash {scenario_list_hash[:12]})\n\n"
            f"{legend(suite, folder, plots)}\n\n{markdown_table(summary, suite)}\n")
