"""Issue 20 item 4: the core resolves learned policies through a registry of loaders
(:mod:`balance_env.policies`), never by importing ``balance_env.agents``.

``balance_env.agents`` registers ``ppo`` and ``sac`` as entry points (``pyproject.toml``);
a loader registered in-process is scored by name like them; a policy object runs as
it is; without the ``rl`` extra a ``ppo:`` name is refused up front, naming the extra.
"""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from balance_env import policies
from balance_env.benchmark import cli, make_suite
from balance_env.benchmark.runner import (
    agent_fingerprint,
    bundled_controllers,
    check_controller,
    is_agent,
    run_episode,
)
from balance_env.env import BalanceEnv
from balance_env.errors import BalanceEnvError, BalanceEnvTypeError, BalanceEnvValueError

ROOT = Path(__file__).resolve().parents[1]
N_JOINTS = BalanceEnv(action_mode="joint_residual").action_space.shape


@dataclasses.dataclass
class ZeroPolicy:
    """The zero action of ``joint_residual`` (open loop through the env)."""

    env_id: str | None = None
    action_mode: str = "joint_residual"
    env_kwargs: dict = dataclasses.field(default_factory=dict)

    def predict(self, obs):
        return np.zeros(N_JOINTS, np.float32)


class ToyLoader:
    def __init__(self):
        self.loads = []

    def check(self, name, action_mode=None):
        if name != "toy:zero":
            raise BalanceEnvValueError(f"no toy policy {name!r}")

    def fingerprint(self, name):
        return f"fp-{name}"

    def load(self, name, action_mode=None, env_kwargs=None):
        self.check(name)
        self.loads.append((name, action_mode, env_kwargs))
        return ZeroPolicy(action_mode=action_mode or "joint_residual")

    def bundled(self, suite=None):
        return ["toy:zero"] if suite in (None, "stand-levels") else []


@pytest.fixture
def toy():
    loader = ToyLoader()
    policies.register_policy_loader("toy", loader)
    try:
        yield loader
    finally:
        policies.unregister_policy_loader("toy")


@pytest.fixture
def scenario():
    (sc,) = [s for s in make_suite("stand-levels", 1) if s.level == 1.0]
    return dataclasses.replace(sc, duration=1.5)


def test_the_agents_register_ppo_and_sac_as_entry_points():
    eps = {ep.name: ep.value for ep in importlib.metadata.entry_points(group=policies.ENTRY_POINT_GROUP)}
    assert eps["ppo"] == "balance_env.agents.policies:ppo" and eps["sac"] == "balance_env.agents.policies:sac"
    loaders = policies.policy_loaders()
    assert {"ppo", "sac"} <= set(loaders) and list(loaders) == sorted(loaders)
    assert all(isinstance(loaders[p], policies.PolicyLoader) for p in ("ppo", "sac"))
    assert is_agent("ppo:stand_residual_ppo") and is_agent("sac:x") and not is_agent("td3:x")
    assert not is_agent("cog_jacobian") and not is_agent("ppo") and not is_agent(3)


SCORE_BY_NAME = """
import json, sys
import balance_env.benchmark.cli, balance_env.benchmark.runner as runner
before = sorted(m for m in sys.modules if m.startswith("balance_env.agents"))
runner.check_controller("ppo:stand_residual_ppo")
fp = runner.agent_fingerprint("ppo:stand_residual_ppo")
print(json.dumps({"before": before, "after": "balance_env.agents.policies" in sys.modules, "fp": fp,
                  "torch": "torch" in sys.modules}))
"""


def test_the_core_reaches_the_agents_only_through_the_entry_point():
    """Importing the benchmark (runner, command line) imports nothing of
    ``balance_env.agents``; a ``ppo:`` name loads its loader through the entry point, and
    checking it or taking its fingerprint imports no torch."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", SCORE_BY_NAME], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got == {"before": [], "after": True, "fp": agent_fingerprint("ppo:stand_residual_ppo"), "torch": False}


def test_an_in_process_loader_is_scored_by_name_and_as_an_object(toy, scenario):
    ref = run_episode("joint_residual", scenario)
    assert run_episode("toy:zero", scenario) == ref  # by name, through the registry
    assert run_episode(ZeroPolicy(), scenario) == ref  # the policy object itself
    assert run_episode("toy:zero", scenario, action_mode="joint_residual", env_kwargs={}) == ref
    assert toy.loads[-2:] == [("toy:zero", None, None), ("toy:zero", "joint_residual", {})]
    assert is_agent("toy:zero") and agent_fingerprint("toy:zero") == "fp-toy:zero"
    check_controller("toy:zero")
    with pytest.raises(BalanceEnvValueError, match="no toy policy 'toy:nope'"):
        check_controller("toy:nope")
    names = bundled_controllers()
    assert "toy:zero" in names and names == sorted(names, key=lambda n: n.partition(":")[2])
    assert "toy:zero" in bundled_controllers("stand-levels") and "toy:zero" not in bundled_controllers("walk-levels")
    with pytest.raises(BalanceEnvValueError, match=r"unknown controller 'nope:x'; known: open_loop.*toy:PATH"):
        check_controller("nope:x")
    with pytest.raises(BalanceEnvValueError, match="unknown controller 'nope:x'"):
        run_episode("nope:x", scenario)
    with pytest.raises(BalanceEnvValueError, match="apply to agents"):
        run_episode(ZeroPolicy(), scenario, action_mode="residual")
    with pytest.raises(BalanceEnvTypeError, match="a controller is a name or a policy"):
        run_episode(object(), scenario)


def test_registration_checks_prefix_and_loader():
    with pytest.raises(BalanceEnvValueError, match="without ':'"):
        policies.register_policy_loader("a:b", ToyLoader())
    with pytest.raises(BalanceEnvValueError, match="lower-case"):
        policies.register_policy_loader("PPO", ToyLoader())
    with pytest.raises(BalanceEnvTypeError, match="lacks fingerprint, bundled"):
        policies.register_policy_loader("half", type("Half", (), {"check": print, "load": print})())
    assert "half" not in policies.policy_loaders()


def test_without_the_rl_extra_a_ppo_name_names_the_extra(monkeypatch, capsys, tmp_path, scenario):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)  # as if the rl extra were not installed
    message = r"needs the rl extra \(pip install 'balance_env\[rl\]'\): stable_baselines3 not installed"
    with pytest.raises(BalanceEnvError, match=message):
        check_controller("ppo:stand_residual_ppo")
    with pytest.raises(BalanceEnvError, match=message):
        run_episode("ppo:stand_residual_ppo", scenario)
    rc = cli.main(["--suite", "stand-levels", "--episodes", "1", "--controllers", "ppo:stand_residual_ppo",
                   "--out", str(tmp_path / "out"), "--no-plots", "--quiet"])
    assert rc == 2 and "balance_env[rl]" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_a_loader_that_fails_to_load_is_named_when_its_prefix_is_used(monkeypatch):
    real = list(importlib.metadata.entry_points(group=policies.ENTRY_POINT_GROUP))
    broken = importlib.metadata.EntryPoint(name="broken", value="no_such_module_xyz:loader",
                                           group=policies.ENTRY_POINT_GROUP)
    monkeypatch.setattr(policies, "entry_points", lambda group: [broken, *real] if group == broken.group else [])
    policies.refresh_policy_loaders()
    try:
        assert is_agent("broken:x") and "broken" not in policies.policy_loaders()
        with pytest.raises(BalanceEnvValueError, match=r"'broken' \(no_such_module_xyz:loader\) could not be "
                                                       r"loaded: ModuleNotFoundError"):
            check_controller("broken:x")
        assert {"ppo", "sac"} <= set(policies.policy_loaders())  # the others still load
    finally:
        monkeypatch.undo()
        policies.refresh_policy_loaders()
