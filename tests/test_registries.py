"""Issue 20 item 1: robots, controllers, suites and action modes are registries.

A toy controller (not a Balancer), a toy suite, a toy action mode and the second robot
(``strider``, by name) are each added in one place and run through ``gym.make`` and
``balance-evaluate``; every registration is undone by its fixture, so nothing leaks
into other tests.  The built-in suites keep their frozen seed ids and their draws.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import balance_env
from balance_env import policies
from balance_env.actions import (
    ACTION_MODES,
    ActionMode,
    action_mode_class,
    action_mode_names,
    make_action_mode,
    register_action_mode,
    unregister_action_mode,
)
from balance_env.balancer import Balancer, BalancerConfig
from balance_env.benchmark import cli
from balance_env.benchmark.runner import check_controller, controller_names, run_episode
from balance_env.benchmark.suites import (
    BUILTIN_SUITES,
    DISCRIMINATING_SUITES,
    LEVEL_UNITS,
    SUITES,
    Scenario,
    Suite,
    SuiteIdError,
    get_suite,
    level_unit,
    make_suite,
    register_suite,
    scenario_hash,
    suite_names,
    unregister_suite,
)
from balance_env.controllers import (
    CONTROLLERS,
    make_controller,
    register_controller,
    unregister_controller,
)
from balance_env.env import BalanceEnv
from balance_env.errors import BalanceEnvError, BalanceEnvTypeError, BalanceEnvValueError
from balance_env.registries import DuplicateNameError, RegistryError, RegistryNameError
from balance_env.robot import (
    DEFAULT_ROBOT,
    get_robot,
    hoap1,
    register_robot,
    robot_name,
    robot_names,
    strider,
    unregister_robot,
)

TOY_SUITE_ID = 9001


# ---------------------------------------------------------------------- the toys
class ConstantOffset:
    """A controller that is not a Balancer: the pattern held, every joint moved by a tiny
    constant offset (plus the action's ``theta_offset``), clipped to the joint limits."""

    def __init__(self, spec, offset: float = 1e-4):
        self.spec, self.offset = spec, offset

    def reset(self, meas, sample) -> None:
        pass

    def step(self, meas, now, nxt, theta_offset=None):
        theta = nxt.theta + self.offset + (0.0 if theta_offset is None else theta_offset)
        return np.clip(theta, self.spec.lower, self.spec.upper), None


class Lean(ActionMode):
    """One number: a forward COG-displacement residual of ``a * lean_scale`` m per tick."""

    name = "toy_lean"
    scale_defaults = {"lean_scale": 2e-5}

    def size(self) -> int:
        return 1

    def apply(self, controller, a):
        return {"dx_residual": np.array([a[0] * self.scales["lean_scale"], 0.0, 0.0])}


def _toy_builder(name, episodes, spec, rng):
    """Standing 0.5 s: no push, then ``episodes`` pushes of 0.2 N·s in a random direction."""
    out = [Scenario(name, 0, "stand", 0.5, (), None)]
    for _ in range(episodes):
        d = float(rng.uniform(0.0, 2 * np.pi))
        push = {"start": 0.2, "impulse": [0.2 * np.cos(d), 0.2 * np.sin(d), 0.0], "duration": 0.05,
                "direction": d}
        out.append(Scenario(name, len(out), "stand", 0.5, (push,), 0.2))
    return out


TOY_SUITE = Suite("toy-stand", TOY_SUITE_ID, "stand", _toy_builder, level_unit="N·s", default_episodes=1)


@dataclasses.dataclass
class LeanPolicy:
    """Leans a little forward all the time (in the toy action mode)."""

    env_id: str | None = None
    action_mode: str = "toy_lean"
    env_kwargs: dict = dataclasses.field(default_factory=dict)

    def predict(self, obs):
        return np.array([0.5], np.float32)


class LeanLoader:
    def check(self, name, action_mode=None):
        if name != "lean:forward":
            raise BalanceEnvValueError(f"no lean policy {name!r}")

    def fingerprint(self, name):
        return "lean-forward"

    def load(self, name, action_mode=None, env_kwargs=None):
        self.check(name)
        return LeanPolicy()

    def bundled(self, suite=None):
        return []


@pytest.fixture
def toy_controller():
    register_controller("toy_hold", ConstantOffset)
    try:
        yield "toy_hold"
    finally:
        unregister_controller("toy_hold")


@pytest.fixture
def toy_mode():
    register_action_mode(Lean)
    try:
        yield Lean.name
    finally:
        unregister_action_mode(Lean.name)


@pytest.fixture
def toy_suite():
    register_suite(TOY_SUITE)
    try:
        yield TOY_SUITE.name
    finally:
        unregister_suite(TOY_SUITE.name)


@pytest.fixture
def lean_policy():
    policies.register_policy_loader("lean", LeanLoader())
    try:
        yield "lean:forward"
    finally:
        policies.unregister_policy_loader("lean")


# ---------------------------------------------------------------------- built-in entries
#: The built-in suites' seed ids, frozen (the positions they had in SUITES when the ids were
#: taken from it; the -oracle twins share their base's).
FROZEN_IDS = {"stand-levels": 0, "stand-random": 1, "walk-levels": 2, "walk-random": 3, "walk-mismatch": 4,
              "envelope": 5, "stand-model-push": 6, "walk-model-push": 7, "stand-model-error": 8,
              "stand-model-error-oracle": 8, "walk-model-error": 10, "walk-model-error-oracle": 10,
              "stand-soft-servo": 12, "walk-soft-servo": 13, "stand-sustained": 14, "stand-slope": 15,
              "stand-step-push": 16, "stand-step-repeated": 18}


def test_the_built_in_suites_keep_their_ids_and_tables():
    assert {n: s.id for n, s in BUILTIN_SUITES.items()} == FROZEN_IDS
    assert SUITES == tuple(FROZEN_IDS) and suite_names()[:len(SUITES)] == SUITES
    assert DISCRIMINATING_SUITES == SUITES[6:16] and all(get_suite(s).discriminating for s in DISCRIMINATING_SUITES)
    assert LEVEL_UNITS["stand-sustained"] == "N" and level_unit("stand-slope") == "°"
    assert level_unit("envelope") == "N·s" and level_unit("walk-mismatch") == ""
    assert get_suite("stand-model-error-oracle").shares_draws_with == "stand-model-error"
    assert [cli.default_episodes(s) for s in ("stand-levels", "stand-model-push", "walk-model-error",
                                              "stand-sustained")] == [4, 10, 40, 8]
    assert controller_names()[:len(CONTROLLERS)] == [*CONTROLLERS] and "joint_residual" in controller_names()
    assert action_mode_names()[:len(ACTION_MODES)] == ACTION_MODES
    assert [m for m in ACTION_MODES if action_mode_class(m).offset_filter] == [
        "joint_residual", "joint_offset", "residual_joint_offset"]
    assert [m for m in ACTION_MODES if not action_mode_class(m).uses_balancer] == ["joint_residual"]
    assert robot_names()[:3] == ("hoap1", "biped25", "strider") and DEFAULT_ROBOT == "hoap1"


@pytest.mark.parametrize(("suite", "episodes", "seed", "digest"), [
    ("stand-levels", 1, 0, "7e32af6f50799bde"),
    ("walk-model-error-oracle", 3, 100, "1bba0d5dfbae0df1"),
    ("stand-slope", 1, 101, "27658c8e3e4c5ff5"),
    ("walk-mismatch", 3, 7, "b0418b5359b2f474"),
])
def test_the_built_in_draws_are_unchanged(suite, episodes, seed, digest):
    """The scenario hashes (first 16 hex digits) the suites had before they became records
    (at 9c0fe06; every suite × seeds 0, 1, 2, 7, 100, 101, 102 was compared then)."""
    assert scenario_hash(make_suite(suite, episodes, seed))[:16] == digest


def _rounded_digest(scenarios) -> str:
    """A scenario list's digest with every float to 10 significant digits."""
    def r(v):
        if isinstance(v, float):
            return float(f"{v:.10g}")
        if isinstance(v, dict):
            return {k: r(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [r(x) for x in v]
        return v
    return hashlib.sha256(json.dumps([r(sc.as_dict()) for sc in scenarios], sort_keys=True).encode()).hexdigest()[:16]


def test_the_envelope_draw_is_unchanged():
    """The envelope's exact hash (``076558a19412f6e1`` at 9c0fe06) holds on the machine the
    suites were written on only: its walking pushes carry the walk pattern's ``J_cap``, whose
    last bits differ on another CPU (2026-12-22, AMD EPYC; docs/golden.md).  Its scenarios to
    10 significant digits are the same everywhere (digest taken at 6f2b42a)."""
    assert _rounded_digest(make_suite("envelope", 1, 0)) == "3fda49a202697de9"


# ---------------------------------------------------------------------- robots
def test_robots_by_name():
    assert get_robot() is hoap1() and get_robot("hoap1") is hoap1() and get_robot("strider") is strider()
    assert get_robot(strider()) is strider()
    assert robot_name(hoap1()) == "hoap1" and robot_name(strider()) == "strider" and robot_name(None) == "hoap1"
    assert BalanceEnv(robot="strider", pushes=None).spec_robot is strider()
    # the default robot's scenarios name no robot (their hashes are unchanged); another's do
    base = make_suite("stand-levels", 1, 0)
    assert make_suite("stand-levels", 1, 0, hoap1()) == base and make_suite("stand-levels", 1, 0, "hoap1") == base
    assert all(sc.robot is None and "robot" not in sc.as_dict() for sc in base)
    other = make_suite("stand-levels", 1, 0, "strider")
    assert all(sc.robot == "strider" for sc in other) and scenario_hash(other) != scenario_hash(base)
    assert Scenario.from_dict(other[0].as_dict()) == other[0]
    sc = dataclasses.replace(other[0], duration=0.1)
    with pytest.raises(BalanceEnvValueError, match="is for robot 'strider', not 'hoap1'"):
        run_episode("open_loop", sc, "hoap1")


def test_a_robot_registered_as_a_spec_or_a_factory():
    calls = []

    def factory():
        calls.append(1)
        return strider()

    register_robot("strider_again", factory)
    try:
        assert "strider_again" in robot_names() and not calls  # built at first use, once
        assert get_robot("strider_again") is strider() and get_robot("strider_again") is strider() and calls == [1]
    finally:
        unregister_robot("strider_again")
    assert "strider_again" not in robot_names()
    register_robot("hoap1_copy", hoap1())
    try:
        assert get_robot("hoap1_copy") is hoap1()
    finally:
        unregister_robot("hoap1_copy")
    register_robot("broken", lambda: "not a robot")
    try:
        with pytest.raises(BalanceEnvTypeError, match="'broken': its factory returned a str, not a RobotSpec"):
            get_robot("broken")
    finally:
        unregister_robot("broken")
    with pytest.raises(BalanceEnvTypeError, match="RobotSpec or a zero-argument function"):
        register_robot("nothing", 3)


# ---------------------------------------------------------------------- the acceptance test
def test_registered_things_run_through_gym_make(toy_controller, toy_mode):
    # the toy action mode on the second robot, by name, with its own scale option
    env = gym.make(balance_env.STAND_ID, robot="strider", action_mode=toy_mode, lean_scale=1e-5, pushes=None)
    assert env.unwrapped.spec_robot is strider() and env.unwrapped.robot_name == "strider"
    assert env.action_space.shape == (1,) and env.unwrapped.action.scales["lean_scale"] == 1e-5
    env.reset(seed=0)
    for _ in range(3):
        _, reward, terminated, _, info = env.step(np.array([1.0], np.float32))
        assert np.isfinite(reward) and not terminated and not info["sim_unstable"]
    env.close()
    # the toy controller (not a Balancer) where a mode runs without a balancer
    env = gym.make(balance_env.STAND_ID, action_mode="joint_residual", controller=toy_controller, pushes=None)
    assert isinstance(env.unwrapped.controller, ConstantOffset) and env.unwrapped.controller_name == toy_controller
    env.reset(seed=0)
    for _ in range(3):
        _, reward, terminated, _, _ = env.step(np.zeros(env.action_space.shape, np.float32))
        assert np.isfinite(reward) and not terminated
    spec, u = hoap1(), env.unwrapped
    want = np.clip(u.pattern.sample(u.sim.tick).theta + 1e-4, spec.lower, spec.upper)
    np.testing.assert_allclose(u.rollout.last_theta, want, rtol=0, atol=1e-12)
    env.close()
    # a mode that acts on the balancer refuses it, naming why
    with pytest.raises(BalanceEnvValueError, match="'residual' acts on the balancer.*'toy_hold' builds a Constant"):
        BalanceEnv(action_mode="residual", controller=toy_controller)
    with pytest.raises(BalanceEnvTypeError, match="unknown BalanceEnv argument.*'lean_scale'"):
        BalanceEnv(action_mode="residual", lean_scale=1e-5)  # another mode's option


def test_registered_things_run_through_evaluate(toy_controller, toy_mode, toy_suite, lean_policy, tmp_path):
    out = tmp_path / "out"
    argv = ["--suite", toy_suite, "--robot", "strider", "--controllers",
            f"open_loop,cog_jacobian,{toy_controller},{lean_policy}", "--episodes", "2", "--workers", "1",
            "--out", str(out), "--no-plots", "--quiet"]
    assert cli.main(argv) == 0
    manifest = json.loads((out / toy_suite / "manifest.json").read_text())
    assert manifest["robot"] == "strider" and manifest["suite"] == toy_suite
    assert [sc["robot"] for sc in manifest["scenarios"]] == ["strider"] * 3
    assert manifest["scenario_hash"] == scenario_hash(make_suite(toy_suite, 2, 0, "strider"))
    records = [json.loads(line) for line in (out / toy_suite / "episodes.jsonl").read_text().splitlines()]
    assert sorted((r["controller"], r["index"]) for r in records) == sorted(
        (c, k) for c in ("open_loop", "cog_jacobian", toy_controller, lean_policy) for k in range(3))
    assert all(r["suite"] == toy_suite and isinstance(r["fallen"], bool) for r in records)
    assert [r["level"] for r in records if r["controller"] == toy_controller] == [None, 0.2, 0.2]
    err = {(r["controller"], r["index"]): r["max_com_error"] for r in records}
    assert all(err[lean_policy, k] > err["cog_jacobian", k] for k in range(3))  # the toy mode acts: it leans
    summary = json.loads((out / toy_suite / "summary.json").read_text())
    assert set(summary["controllers"]) == {"open_loop", "cog_jacobian", toy_controller, lean_policy}
    # the same episode, run directly: the registered controller by name on the scenario's own robot
    sc = make_suite(toy_suite, 2, 0, "strider")[1]
    direct = run_episode(toy_controller, sc)
    rec = next(r for r in records if r["controller"] == toy_controller and r["index"] == 1)
    assert {k: rec[k] for k in direct} == direct


def test_the_toy_suite_draws_from_its_own_id(toy_suite):
    a, b = make_suite(toy_suite, 3, 5), make_suite(toy_suite, 3, 5)
    assert a == b and scenario_hash(make_suite(toy_suite, 3, 6)) != scenario_hash(a)
    rng = np.random.default_rng([5, TOY_SUITE_ID, 20021])
    assert a[1].pushes[0]["direction"] == float(rng.uniform(0.0, 2 * np.pi))
    assert level_unit(toy_suite) == "N·s" and cli.default_episodes(toy_suite) == 1
    assert cli.default_controllers(toy_suite, "strider") == ["open_loop", "cog_jacobian"]


# ---------------------------------------------------------------------- errors
def test_a_name_taken_is_a_duplicate_error(toy_controller, toy_mode, toy_suite):
    with pytest.raises(DuplicateNameError, match="'cog_jacobian' is a built-in controller"):
        register_controller("cog_jacobian", ConstantOffset)
    with pytest.raises(DuplicateNameError, match="'toy_hold' is already a registered controller"):
        register_controller(toy_controller, BalancerConfig())
    with pytest.raises(DuplicateNameError, match="'toy_lean' is already a registered action_mode"):
        register_action_mode(Lean)
    with pytest.raises(DuplicateNameError, match="'residual' is a built-in action_mode"):
        register_action_mode(type("Residual2", (Lean,), {"name": "residual"}))
    with pytest.raises(DuplicateNameError, match="'toy-stand' is already a registered suite"):
        register_suite(dataclasses.replace(TOY_SUITE, id=TOY_SUITE_ID + 1))
    with pytest.raises(DuplicateNameError, match="'strider' is a built-in robot"):
        register_robot("strider", strider())
    for err in (DuplicateNameError, RegistryError, BalanceEnvValueError, ValueError, BalanceEnvError):
        with pytest.raises(err):
            register_suite(TOY_SUITE)


def test_a_suite_id_another_suite_has_is_refused(toy_suite):
    with pytest.raises(SuiteIdError, match=r"id 8 is the seed id of stand-model-error, stand-model-error-oracle"):
        register_suite(Suite("my-stand", 8, "stand", _toy_builder))
    with pytest.raises(SuiteIdError, match=f"id {TOY_SUITE_ID} is the seed id of toy-stand"):
        register_suite(Suite("my-stand", TOY_SUITE_ID, "stand", _toy_builder))
    with pytest.raises(SuiteIdError, match="shares the draws of 'toy-stand', which is not a suite of id 3"):
        register_suite(Suite("my-stand", 3, "stand", _toy_builder, shares_draws_with=toy_suite))
    assert "my-stand" not in suite_names()
    # sharing a suite's draws on purpose, as the -oracle twins do
    twin = register_suite(Suite("toy-stand-twin", TOY_SUITE_ID, "stand", _toy_builder, shares_draws_with=toy_suite))
    try:
        a, b = make_suite(toy_suite, 2, 1), make_suite(twin.name, 2, 1)
        assert [sc.pushes for sc in a] == [sc.pushes for sc in b]
    finally:
        unregister_suite(twin.name)


@pytest.mark.parametrize(("lookup", "message"), [
    (lambda: make_controller("cog_jacobain", hoap1()), r"unknown controller 'cog_jacobain'; known: open_loop, "
                                                      r".*; did you mean 'cog_jacobian'\?$"),
    (lambda: make_suite("stand-level", 1), r"unknown suite 'stand-level'; known: stand-levels, .*; did you mean "
                                           r"'stand-levels'\?$"),
    (lambda: make_action_mode("residul", 20), r"unknown action_mode 'residul'; allowed: gains, .*; did you mean "
                                              r"'residual'\?$"),
    (lambda: get_robot("strder"), r"unknown robot 'strder'; known: hoap1, biped25, strider; did you mean "
                                  r"'strider'\?$"),
    (lambda: unregister_suite("stand-levls"), r"unknown suite 'stand-levls'.*did you mean 'stand-levels'\?$"),
])
def test_an_unknown_name_lists_the_known_ones(lookup, message):
    with pytest.raises(BalanceEnvValueError, match=message):
        lookup()


def test_the_registered_names_are_listed_and_suggested(toy_controller, toy_suite):
    with pytest.raises(BalanceEnvValueError, match=r"known: .*toy_hold; did you mean 'toy_hold'\?$"):
        make_controller("toy_hodl", hoap1())
    with pytest.raises(BalanceEnvValueError, match=r"known: .*toy-stand; did you mean 'toy-stand'\?$"):
        make_suite("toy-stnd", 1)
    check_controller(toy_controller)


def test_bad_registrations_are_refused():
    for name in ("ppo:mine", "a,b", "with space", "", "-x"):
        with pytest.raises(RegistryNameError, match="is not allowed"):
            register_controller(name, ConstantOffset)
    with pytest.raises(RegistryNameError, match="'joint_residual' is reserved"):
        register_controller("joint_residual", ConstantOffset)
    with pytest.raises(BalanceEnvTypeError, match="register a BalancerConfig or a function"):
        register_controller("nope", "cog_jacobian")
    with pytest.raises(RegistryError, match="'cog_jacobian' is a built-in controller: it cannot be unregistered"):
        unregister_controller("cog_jacobian")
    with pytest.raises(RegistryError, match="built-in suite"):
        unregister_suite("stand-levels")
    with pytest.raises(RegistryError, match="built-in robot"):
        unregister_robot("hoap1")
    with pytest.raises(BalanceEnvTypeError, match="subclass of balance_env.actions.ActionMode"):
        register_action_mode(ConstantOffset)
    shared = type("Shared", (Lean,), {"name": "toy_shared", "scale_defaults": {"residual_scale": 1e-4}})
    with pytest.raises(BalanceEnvValueError, match="'residual_scale' is a shared scale option, its default is 5e-05"):
        register_action_mode(shared)
    with pytest.raises(BalanceEnvTypeError, match="register a balance_env.benchmark.suites.Suite"):
        register_suite({"name": "x"})
    with pytest.raises(BalanceEnvValueError, match="pattern 'run'"):
        register_suite(Suite("x-run", 777, "run", _toy_builder))
    assert "x-run" not in suite_names() and "nope" not in controller_names()


def test_a_factory_that_builds_no_controller_is_refused():
    register_controller("toy_none", lambda spec: object())
    register_controller("toy_opts", ConstantOffset)
    register_controller("toy_variant", BalancerConfig(joints="legs"))
    try:
        with pytest.raises(BalanceEnvTypeError, match="'toy_none': its factory returned a object"):
            make_controller("toy_none", hoap1())
        assert make_controller("toy_opts", hoap1(), offset=2e-4).offset == 2e-4
        with pytest.raises(BalanceEnvValueError, match="'toy_opts' does not take the options"):
            make_controller("toy_opts", hoap1(), gain=1.0)
        # a registered BalancerConfig is a balancer: the balancer modes take it
        env = BalanceEnv(action_mode="gains", controller="toy_variant", pushes=None)
        assert isinstance(env.controller, Balancer) and env.controller.config == BalancerConfig(joints="legs")
        with pytest.raises(BalanceEnvValueError, match="'joint_residual' runs without a balancer"):
            BalanceEnv(action_mode="joint_residual", controller="toy_variant")
    finally:
        for name in ("toy_none", "toy_opts", "toy_variant"):
            unregister_controller(name)


def test_registrations_are_undone(toy_controller):
    assert toy_controller in controller_names()
    with balance_env.controllers._REGISTRY.registered("toy_ctx", ConstantOffset):
        assert "toy_ctx" in controller_names()
    assert "toy_ctx" not in controller_names()


def test_nothing_is_left_registered():
    """Run after the others in this module (and in any order under xdist): the fixtures
    undid every registration."""
    assert "toy_hold" not in controller_names() and "toy_lean" not in action_mode_names()
    assert "toy-stand" not in suite_names() and "strider_again" not in robot_names()


def test_the_extending_guide_runs(tmp_path):
    """docs/extending.md's code blocks, in order, as one script (in a process of its own:
    its registrations stay there)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "extending.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, flags=re.S)
    assert len(blocks) == 5
    script = "\n".join([*blocks, "import pathlib",
                        "print('ok', sorted(p.name for p in pathlib.Path('results-extending').iterdir()))", ""])
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert proc.stdout.strip().splitlines()[-1] == "ok ['stand-short']"
    manifest = json.loads((tmp_path / "results-extending" / "stand-short" / "manifest.json").read_text())
    assert manifest["robot"] == "my_strider" and len(manifest["scenarios"]) == 2
