"""Seeded push-recovery benchmarks: scenario suites, the episode runner, statistics, reports.

The rooms:

* :mod:`.suites`: the deterministic scenario lists (:func:`make_suite`,
  :func:`scenario_hash`, :class:`Scenario`);
* :mod:`.runner`: one scenario with one controller (:func:`run_episode`,
  :func:`envelope_search`), the same fall check and metrics on every path;
* :mod:`.stats`: fall rates with Wilson intervals, critical levels, paired comparisons
  (:func:`summarize`, :func:`paired_difference`, :func:`mcnemar_p`);
* :mod:`.report`: the printed / Markdown tables (:func:`comparison_table`: suites × controllers);
* :mod:`.store`: a results folder (manifest, strict reading of ``episodes.jsonl``);
* :mod:`.cli`: the ``evaluate`` command line (``balance-evaluate``).
"""

from __future__ import annotations

from .report import comparison_table, display_name, legend, markdown_table
from .runner import (
    CHECK_PERIOD,
    agent_fingerprint,
    bundled_controllers,
    check_controller,
    controller_names,
    envelope_search,
    is_agent,
    run_episode,
)
from .stats import critical_level, mcnemar_p, paired_difference, summarize, wilson_interval
from .store import code_hash, library_versions, read_records
from .suites import (
    DISCRIMINATING_SUITES,
    ENVELOPE_DIRECTIONS,
    STAND_LEVELS,
    SUITES,
    WALK_LEVELS,
    Scenario,
    level_unit,
    make_suite,
    scenario_hash,
)

__all__ = [
    "SUITES", "STAND_LEVELS", "WALK_LEVELS", "ENVELOPE_DIRECTIONS", "CHECK_PERIOD", "Scenario", "make_suite",
    "scenario_hash", "run_episode", "envelope_search", "wilson_interval", "critical_level", "summarize",
    "controller_names", "check_controller", "is_agent", "bundled_controllers", "markdown_table", "legend",
    "display_name", "code_hash", "library_versions", "read_records", "agent_fingerprint", "DISCRIMINATING_SUITES",
    "level_unit", "paired_difference", "mcnemar_p", "comparison_table",
]
