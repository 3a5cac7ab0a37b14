"""The printed / Markdown form of a benchmark summary.

:func:`markdown_table` is the table alone (``summary.md`` and the README hold it);
:func:`legend` says how to read it; :func:`comparison_table` is the suites ×
controllers table of a whole run (the README's standard comparison).  Agents are shown by name (``ppo:NAME``, the run
folder's name), not by path: :func:`display_name`.  Over scenario draws (``evaluate.py
--suite-seeds``): :func:`pooled_report` (a suite's ``pooled.md``) and
:func:`pooled_comparison_table` (suites × controllers, ``pooled.md`` of the run).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..controllers import CONTROLLERS
from .suites import DISCRIMINATING_SUITES, DRAW_SPLITS, STEPPING_SUITES, level_unit

__all__ = ["display_name", "markdown_table", "legend", "report", "comparison_table", "draws_label",
           "pooled_markdown", "pooled_report", "pooled_comparison_table"]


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


def _p(p: float) -> str:
    return f"{p:.2g}" if p < 0.01 else f"{p:.2f}"


def _delta(d: dict) -> str:
    return f"{d['delta']:+.2f} [{d['ci95'][0]:+.2f}, {d['ci95'][1]:+.2f}]"


def _rate(row: dict) -> str:
    return f"{row['fall_rate']:.2f} [{row['ci95'][0]:.2f}, {row['ci95'][1]:.2f}] (n={row['episodes']})"


def markdown_table(summary: dict, suite: str) -> str:
    """The summary as a Markdown table: per controller the fall rate over all episodes
    with its 95 % Wilson interval, the paired difference with the reference controller
    (bootstrap 95 % interval) and McNemar's exact p (b:c the discordant scenarios),
    then per push level the fall rate (and its Δ, p), and the critical level."""
    ctrls = summary["controllers"]
    names = _names(ctrls)
    if suite == "envelope":
        lines = ["| controller | pattern | min critical impulse (N·s) | mean (N·s) |", "|---|---|---|---|"]
        for c, e in ctrls.items():
            for pattern, v in e.items():
                lines.append(f"| {names[c]} | {pattern} | {v['min']:.2f} | {v['mean']:.2f} |")
        return "\n".join(lines)
    ref = summary.get("reference")
    levels = sorted({row["level"] for e in ctrls.values() for row in e["levels"] if row["level"] is not None})
    unit = _unit(suite)
    head = ["controller", "fall rate [Wilson 95 %] (n)"]
    if ref is not None:
        head += [f"Δ vs {display_name(ref)} [bootstrap 95 %]", "McNemar p (b:c)"]
    head += [f"{lv:g} {unit}" for lv in levels]
    if levels:
        head.append(f"critical ({unit})")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c, e in ctrls.items():
        pooled = e.get("pooled") or e["levels"][0]
        paired = e.get("paired")
        cells = [names[c], _rate(pooled)]
        if ref is not None:
            if paired is None:
                cells += ["(reference)" if c == ref else "–", "–"]
            else:
                q = paired["pooled"]
                cells += [_delta(q), f"{_p(q['p'])} ({q['b']}:{q['c']})"]
        by = {row["level"]: row for row in e["levels"]}
        by_paired = {row["level"]: row for row in paired["levels"]} if paired else {}
        for lv in levels:
            row = by.get(lv)
            if row is None:
                cells.append("–")
                continue
            cell = _rate(row)
            q = by_paired.get(lv)
            if q is not None:
                cell += f"; Δ {q['delta']:+.2f}, p {_p(q['p'])}"
            cells.append(cell)
        if levels:
            crit = e.get("critical_level")
            cells.append("> max" if crit is None else f"{crit:.2f}")
        lines.append("| " + " | ".join(cells) + " |")
    for base, g in (summary.get("seed_groups") or {}).items():
        rate = float(np.mean([ctrls[m]["pooled"]["fall_rate"] for m in g["members"]]))
        cells = [f"{display_name(base)} ({g['seeds']} seeds, mean)", f"{rate:.2f} (n={g['n']} × {g['seeds']})",
                 _delta(g), f"{_p(g['p'])} (bootstrap over seeds and scenarios)"]
        cells += ["–"] * (len(head) - len(cells))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _unit(suite: str) -> str:
    return level_unit(suite)


def legend(suite: str, folder: Path | str | None = None, plots: bool = True) -> str:
    """How to read :func:`markdown_table` of ``suite`` (and where its files are)."""
    if suite == "envelope":
        text = ("Cells: the largest single push survived (N·s), by bisection to 0.05 N·s, over 16 push "
                "directions: their minimum and mean.")
    else:
        unit = {"× J_cap": "multiples of J_cap, the capture impulse of the push's direction",
                "N·s": "push impulse in N·s", "N": "force of a push lasting 0.2–1 s, in N",
                "°": "final floor tilt in degrees",
                "× statue": "multiples of the locked-joint statue's critical push in the push's "
                            "direction"}.get(level_unit(suite), "no levels")
        text = (f"Cells: fall rate [95 % Wilson interval] (n = episodes), over all episodes and per push level "
                f"({unit}). Δ: the paired fall-rate difference with the reference controller on the same "
                "scenarios (positive: falls more often), with its paired bootstrap 95 % interval (10,000 "
                "resamples of the scenarios, within each level); p: McNemar's exact test on the discordant "
                "scenarios (b: only this controller falls, c: only the reference). critical: the level where "
                "the fall-rate grid first crosses 50 % (linear interpolation between levels; '> max': never).")
    if folder is not None:
        text += (f" Files: {folder}/ (manifest.json, episodes.jsonl, summary.json, summary.md"
                 f"{('' if not plots else ', envelope.png' if suite == 'envelope' else ', fall_rate.png')}).")
    return text


def report(summary: dict, suite: str, seed: int, scenario_list_hash: str, folder: Path | str | None = None,
           plots: bool = True) -> str:
    """The heading, legend and table of one suite, as printed and written to ``summary.md``."""
    return (f"### {suite} (seed {seed}, scenario hash {scenario_list_hash[:12]})\n\n"
            f"{legend(suite, folder, plots)}\n\n{markdown_table(summary, suite)}\n")


def _sensing(summary: dict) -> str:
    """The sensing a suite's worlds use (the discriminating and the stepping suites:
    estimated but for the ``-oracle`` twins; the other suites: the oracle)."""
    suite = summary.get("suite", "")
    estimated = (*DISCRIMINATING_SUITES, *STEPPING_SUITES)
    return "estimated" if suite in estimated and not suite.endswith("-oracle") else "oracle"


def _ordered(controllers) -> list[str]:
    """Open loop and the analytic controllers in :data:`CONTROLLERS` order (the pure
    method, its variants, the best analytic one last), then the agents by name."""
    order = {c: k for k, c in enumerate(CONTROLLERS)}
    return sorted(controllers, key=lambda c: (0, order[c], "") if c in order else (1, 0, display_name(c)))


def _rate_cell(pooled: dict, entry: dict, is_reference: bool) -> str:
    """A comparison-table cell: the fall rate, then the paired Δ and p against the
    reference (bold at p < 0.01), or "(ref.)" for the reference itself."""
    cell = f"{pooled['fall_rate']:.2f} (n={pooled['episodes']})"
    q = (entry.get("paired") or {}).get("pooled")
    if q is not None:
        text = f"Δ {_delta(q)}, p {_p(q['p'])}"
        cell += f"; **{text}**" if q["p"] < 0.01 else f"; {text}"
    elif is_reference:
        cell += " (ref.)"
    return cell


def _seed_group_cell(summary: dict, group: dict, q: dict) -> str:
    """A seed group's cell: the seeds' mean fall rate and the seed-aggregated Δ and p (``q``)."""
    rate = float(np.mean([summary["controllers"][m]["pooled"]["fall_rate"] for m in group["members"]]))
    text = f"Δ {_delta(q)}, p {_p(q['p'])}"
    return f"{rate:.2f} ({q['seeds']} seeds × n={q['n']}); " + (f"**{text}**" if q["p"] < 0.01 else text)


def comparison_table(summaries: dict[str, dict]) -> str:
    """Suites × controllers: per cell the fall rate over the suite's scenarios and, for
    every controller but the reference, the paired Δ with its bootstrap 95 % interval
    and McNemar's p (**bold**: p < 0.01).  Envelope summaries are left out."""
    summaries = {s: v for s, v in summaries.items() if s != "envelope"}
    ctrls = _ordered(dict.fromkeys(c for v in summaries.values() for c in v["controllers"]))
    names = _names(ctrls)
    groups = list(dict.fromkeys(b for v in summaries.values() for b in (v.get("seed_groups") or {})))
    refs = sorted({v.get("reference") for v in summaries.values() if v.get("reference")})
    head = ["suite", "sensing", *[names[c] for c in ctrls], *[f"{display_name(b)} (seeds)" for b in groups]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for suite, v in summaries.items():
        cells = [suite, _sensing(v)]
        for c in ctrls:
            e = v["controllers"].get(c)
            if e is None:
                cells.append("–")
                continue
            cells.append(_rate_cell(e.get("pooled") or e["levels"][0], e, c == v.get("reference")))
        for b in groups:
            g = (v.get("seed_groups") or {}).get(b)
            cells.append("–" if g is None else _seed_group_cell(v, g, g))
        lines.append("| " + " | ".join(cells) + " |")
    ref = ", ".join(refs) if refs else "none"
    return (f"Fall rate (n = scenarios) of every controller on every suite; Δ: the paired fall-rate difference "
            f"with the reference ({ref}) on the same scenarios, bootstrap 95 % interval; p: McNemar's exact test "
            f"(bold: p < 0.01).\n\n" + "\n".join(lines) + "\n")


def draws_label(draws) -> str:
    """``"100, 101, 102 (reporting)"``: the suite seeds, and the split's name where they are one."""
    draws = [int(d) for d in draws]
    name = next((k for k, v in DRAW_SPLITS.items() if list(v) == draws), None)
    return ", ".join(map(str, draws)) + (f" ({name})" if name else "")


def _pooled_rate(row: dict) -> str:
    if not row["episodes"]:
        return "– (n=0)"
    return _rate(row)


def _incomplete_note(pooled: dict) -> str:
    if pooled.get("complete", True):
        return ""
    parts = [f"seed {s}: " + ", ".join(f"{display_name(c)} lacks {k} of its {pooled['scenarios'][s]} scenarios"
                                       for c, k in miss.items())
             for s, miss in pooled["incomplete"].items()]
    kept = ", ".join(map(str, pooled["pooled_draws"])) or "none"
    return (f"**Incomplete draws, left out of the pooled figures**: {'; '.join(parts)}. Pooled over the draws: "
            f"{kept}; rerun with --resume to complete them.")


def pooled_markdown(pooled: dict) -> str:
    """:func:`~balance_env.benchmark.stats.summarize_draws` as a Markdown table: per
    controller the fall rate of every draw, the pooled fall rate [Wilson 95 %], the
    pooled paired Δ with the reference [hierarchical bootstrap 95 %] and its upper end
    (the criterion "upper end ≤ +0.05" reads it), the stratified McNemar p (Σb:Σc), and
    every draw's Δ and McNemar p."""
    ctrls = pooled["controllers"]
    names = _names(ctrls)
    ref = pooled.get("reference")
    draws = pooled["draws"]
    head = ["controller", *[f"seed {s}" for s in draws], "pooled fall rate [Wilson 95 %] (n)"]
    if ref is not None:
        head += [f"pooled Δ vs {display_name(ref)} [hierarchical bootstrap 95 %]", "upper 95 %",
                 "stratified McNemar p (Σb:Σc)", "Δ per draw (McNemar p)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for c, e in ctrls.items():
        cells = [names[c]]
        for row in e["draws"]:
            cell = "–" if not row["episodes"] else f"{row['fall_rate']:.2f} ({row['falls']}/{row['episodes']})"
            cells.append(cell if row["complete"] else f"{cell} incomplete")
        cells.append(_pooled_rate(e["pooled"]))
        if ref is not None:
            paired = e.get("paired")
            if paired is None:
                cells += ["(reference)" if c == ref else "–", "–", "–", "–"]
            else:
                q = paired["pooled"]
                cells += [_delta(q), f"{q['ci95'][1]:+.3f}", f"{_p(q['p'])} ({q['b']}:{q['c']})",
                          "; ".join(f"{r['draw']}: {r['delta']:+.2f} ({_p(r['p'])})" for r in paired["draws"])]
        lines.append("| " + " | ".join(cells) + " |")
    for base, g in (pooled.get("seed_groups") or {}).items():
        q = g["pooled"]
        rate = float(np.mean([ctrls[m]["pooled"]["fall_rate"] for m in g["members"]]))
        cells = [f"{display_name(base)} ({q['seeds']} seeds, mean)", *["–"] * len(draws),
                 f"{rate:.2f} (n={q['n']} × {q['seeds']})", _delta(q), f"{q['ci95'][1]:+.3f}",
                 f"{_p(q['p'])} (bootstrap over draws, scenarios and seeds)",
                 "; ".join(f"{r['draw']}: {r['delta']:+.2f}" for r in g["draws"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def pooled_report(pooled: dict, suite: str, folder: Path | str | None = None) -> str:
    """The heading, legend and table of a suite pooled over its draws (``pooled.md``)."""
    text = (f"Cells: per draw (suite seed) the fall rate (falls/episodes); pooled: over every scenario of the pooled "
            f"draws, with its 95 % Wilson interval. Δ: the paired fall-rate difference with the reference on the "
            f"same scenarios, (Σb − Σc)/Σn, with a hierarchical percentile bootstrap 95 % interval (the draws "
            f"resampled, then the scenarios within each draw and push level; "
            f"{pooled.get('bootstrap', {}).get('resamples', 0):,} resamples); p: the exact stratified McNemar "
            f"test (strata: draws and levels), the binomial test of Σb in Σ(b + c) (b: only this controller "
            f"falls, c: only the reference). See docs/draws.md.")
    if folder is not None:
        text += (f" Files: {folder}/pooled.json, {folder}/pooled.md, and one results folder per draw, "
                 f"{folder}/seed-<S>/.")
    note = _incomplete_note(pooled)
    return (f"### {suite}, pooled over the draws {draws_label(pooled['draws'])}\n\n{text}\n\n"
            + (f"{note}\n\n" if note else "") + f"{pooled_markdown(pooled)}\n")


def pooled_comparison_table(pooled_by_suite: dict[str, dict]) -> str:
    """Suites × controllers over scenario draws: per cell the pooled fall rate and, for
    every controller but the reference, the pooled paired Δ [hierarchical bootstrap
    95 %] and the stratified McNemar p (**bold**: p < 0.01); an incomplete suite is
    marked."""
    ctrls = _ordered(dict.fromkeys(c for v in pooled_by_suite.values() for c in v["controllers"]))
    names = _names(ctrls)
    groups = list(dict.fromkeys(b for v in pooled_by_suite.values() for b in (v.get("seed_groups") or {})))
    refs = sorted({v.get("reference") for v in pooled_by_suite.values() if v.get("reference")})
    draws = sorted({draws_label(v["draws"]) for v in pooled_by_suite.values()})
    head = ["suite", "sensing", *[names[c] for c in ctrls], *[f"{display_name(b)} (seeds)" for b in groups]]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for suite, v in pooled_by_suite.items():
        cells = [suite if v.get("complete", True) else f"{suite} (incomplete draws left out)",
                 _sensing({"suite": suite})]
        for c in ctrls:
            e = v["controllers"].get(c)
            if e is None or not e["pooled"]["episodes"]:
                cells.append("–")
                continue
            cells.append(_rate_cell(e["pooled"], e, c == v.get("reference")))
        for b in groups:
            g = (v.get("seed_groups") or {}).get(b)
            cells.append("–" if g is None else _seed_group_cell(v, g, g["pooled"]))
        lines.append("| " + " | ".join(cells) + " |")
    ref = ", ".join(refs) if refs else "none"
    return (f"Pooled over the scenario draws {'; '.join(draws)}: fall rate (n = scenarios of all draws) of every "
            f"controller on every suite; Δ: the paired fall-rate difference with the reference ({ref}), "
            f"hierarchical bootstrap 95 % interval (draws, then scenarios); p: the exact stratified McNemar test "
            f"(bold: p < 0.01).\n\n" + "\n".join(lines) + "\n")
