"""``evaluate --trust-agent``: SB3's full loader only when asked, and only for that run."""

from __future__ import annotations

import os

from balance_env.benchmark import cli


def test_trust_agent_sets_the_loader_switch_for_the_run_only(monkeypatch, tmp_path):
    monkeypatch.delenv("BALANCE_ENV_TRUST_AGENT", raising=False)
    seen = []
    monkeypatch.setattr(cli, "run_suites", lambda *a, **k: seen.append(os.environ.get("BALANCE_ENV_TRUST_AGENT")))
    args = ["--suite", "stand-model-error", "--controllers", "open_loop", "--no-plots", "--quiet", "--out",
            str(tmp_path)]
    assert cli.main(args) == 0
    assert cli.main([*args, "--trust-agent"]) == 0
    assert seen == [None, "1"]
    assert "BALANCE_ENV_TRUST_AGENT" not in os.environ


def test_trust_agent_restores_a_value_the_caller_had(monkeypatch, tmp_path):
    monkeypatch.setenv("BALANCE_ENV_TRUST_AGENT", "0")
    assert cli.main(["--suite", "no-such-suite", "--trust-agent", "--out", str(tmp_path)]) == 2
    assert os.environ["BALANCE_ENV_TRUST_AGENT"] == "0"
