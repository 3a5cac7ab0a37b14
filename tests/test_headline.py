"""The README's headline numbers and docs/reporting.md's tables are the stored summaries'.

The reporting runs' pooled numbers are committed as JSON (``scripts/draws_table.py ...
--json``: reference → suite → controller → falls, n, Δ, its 95 % interval, p, b, c):
``docs/reporting_draws.json`` (first claim, commit 94662d6) and
``docs/reporting_draws_damped.json`` (second claim, commit 4257e3a), and
``docs/reporting_learned.json`` (the learned layer, docs/learned.md).  Every number of the
README's results table and of docs/reporting.md's pooled tables is checked against them,
so a table edited by hand, or left behind when the summaries are regenerated, fails here.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FIRST = json.loads((ROOT / "docs" / "reporting_draws.json").read_text())
SECOND = json.loads((ROOT / "docs" / "reporting_draws_damped.json").read_text())
LEARNED = json.loads((ROOT / "docs" / "reporting_learned.json").read_text())
_SUP = str.maketrans("⁰¹²³⁴⁵⁶⁷⁸⁹⁻", "0123456789-")


def _falls(summary: dict, suite: str, controller: str) -> int:
    """A controller's falls in a suite, read against whichever reference is not itself."""
    for ref, suites in summary.items():
        if ref != controller and controller in suites.get(suite, {}):
            return suites[suite][controller]["falls"]
    raise KeyError((suite, controller))


def _number(text: str) -> float:
    """``−0.125``, ``+0.05``, ``0.008``, ``6·10⁻⁵`` as a float."""
    text = text.strip().replace("−", "-").replace("+", "")
    if "·10" in text:
        mantissa, exponent = text.split("·10")
        return float(f"{mantissa}e{int(exponent.translate(_SUP))}")
    return float(text)


def _one_digit(p: float) -> float:
    return float(f"{p:.1g}")


def _readme_rows() -> list[list[str]]:
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Results\n"):text.index("## Known limits")]
    rows = [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in section.splitlines() if line.startswith("| ") and not line.startswith("| suite")]
    assert len(rows) >= 7, "the README's results table is missing"
    return rows


def test_readme_headline_falls_are_the_summaries():
    columns = [("open_loop", SECOND), ("cog_jacobian", SECOND), ("cog_jacobian_robust", FIRST),
               ("cog_jacobian_compliant", FIRST), ("cog_jacobian_damped", SECOND)]
    checked = 0
    for row in _readme_rows():
        suites = [s.strip().replace("(±oracle)", "").strip() for s in row[0].split(",")]
        if "(±oracle)" in row[0]:  # "stand-model-error (±oracle), ..." : both sensings
            suites = [suites[0], suites[0] + "-oracle", *suites[1:]]
        for k, (controller, summary) in enumerate(columns):
            values = [int(v.strip().strip("*")) for v in row[1 + k].split(",")]
            assert len(values) == len(suites), row
            for suite, value in zip(suites, values):
                assert value == _falls(summary, suite, controller), (suite, controller, value)
                checked += 1
    assert checked == 50  # ten suites × five controllers


def test_readme_headline_deltas_and_p_are_the_summaries():
    pattern = re.compile(r"([−+]\d\.\d{3}) \[([−+]\d\.\d{3}), ([−+]\d\.\d{3})\], (\S+)")
    checked = 0
    for row in _readme_rows():
        m = pattern.match(row[6])
        if m is None:
            assert row[6] == "0", row  # the suites where nothing differs
            continue
        s = SECOND["open_loop"][row[0]]["cog_jacobian_damped"]
        delta, lo, hi, p = (_number(x) for x in m.groups())
        assert (delta, lo, hi) == (round(s["delta"], 3), round(s["ci95"][0], 3), round(s["ci95"][1], 3)), row[0]
        assert p == _one_digit(s["p"]), (row[0], p, s["p"])
        checked += 1
    assert checked == 6


@pytest.mark.parametrize("page,summary", [("reporting.md", FIRST), ("reporting.md", SECOND), ("learned.md", LEARNED)],
                         ids=["first claim", "second claim", "learned layer"])
def test_reporting_tables_are_the_summaries(page, summary):
    """docs/reporting.md's and docs/learned.md's pooled tables (``draws_table.py``'s
    Markdown) against the JSON."""
    text = (ROOT / "docs" / page).read_text()
    num = r"([+-]\d\.\d{3})"
    cell = re.compile(rf"(\d+)/(\d+)(?:; Δ {num} \[{num}, {num}\], p (\S+) \((\d+):(\d+)\))?")
    checked = 0
    for block in re.split(r"\n#### against ", text)[1:]:
        ref = block.split(" ", 1)[0]
        table = block.split("\n\n", 2)[1]  # the title line, a blank line, then the table
        header, *lines = [line for line in table.splitlines() if line.startswith("| ")]
        controllers = [c.strip() for c in header.strip().strip("|").split("|")][2:]
        if ref not in summary or set(controllers) - {ref} - set(next(iter(summary[ref].values()))):
            continue  # the other claim's table
        for line in lines[1:]:
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            suite = cells[0]
            for controller, text_cell in zip(controllers, cells[2:]):
                m = cell.match(text_cell)
                assert m, text_cell
                if controller == ref:
                    continue
                s = summary[ref][suite][controller]
                assert (int(m[1]), int(m[2])) == (s["falls"], s["n"]), (ref, suite, controller)
                assert float(m[3]) == round(s["delta"], 3) and float(m[4]) == round(s["ci95"][0], 3)
                assert float(m[5]) == round(s["ci95"][1], 3)
                assert float(m[6]) == float(f"{s['p']:.2g}"), (ref, suite, controller, m[6], s["p"])
                assert (int(m[7]), int(m[8])) == (s["b"], s["c"])
                checked += 1
    suites = next(iter(summary.values()))
    assert checked >= len(summary) * len(suites) * (len(suites["walk-soft-servo"]) - 1)
