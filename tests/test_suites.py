"""The discriminating suites: their distributions, determinism, and the runner's use of their worlds."""

import dataclasses
import math

import numpy as np
import pytest

from balance_env.benchmark import make_suite, run_episode, scenario_hash
from balance_env.benchmark.suites import (
    DISCRIMINATING_SUITES,
    MODEL_PUSH_STAND_LEVELS,
    SLOPE_LEVELS,
    STEPPING_SUITES,
    SUITES,
    SUSTAINED_LEVELS,
    TRUNK_COM_SHIFT,
    Scenario,
    level_unit,
)
from balance_env.robot import hoap1
from balance_env.world import WorldSample

SPEC = hoap1()


@pytest.mark.parametrize("name", DISCRIMINATING_SUITES)
def test_suite_is_deterministic_and_round_trips(name):
    a, b = make_suite(name, 2, 3), make_suite(name, 2, 3)
    assert scenario_hash(a) == scenario_hash(b)
    assert scenario_hash(make_suite(name, 2, 4)) != scenario_hash(a)
    for sc in a:
        assert Scenario.from_dict(sc.as_dict()) == sc
        if sc.world is not None:
            assert WorldSample.from_dict(sc.world).check(SPEC).as_dict() == sc.world
    assert level_unit(name) != "" or all(sc.level is None for sc in a)


def test_first_release_suites_keep_their_scenario_form():
    for name in SUITES:
        if name in DISCRIMINATING_SUITES or name.startswith("walk") or name == "envelope" or name in STEPPING_SUITES:
            continue
        assert all("world" not in sc.as_dict() for sc in make_suite(name, 1))


def test_model_error_worlds_follow_the_stated_distribution():
    scs = make_suite("stand-model-push", 5, 0)
    assert sorted({sc.level for sc in scs}) == list(MODEL_PUSH_STAND_LEVELS)
    trunk = SPEC.trunk_body_id
    for sc in scs:
        w = WorldSample.from_dict(sc.world)
        f = np.array(w.mass_factors)
        assert f[0] == 1.0 and np.all((f[1:] >= 0.9) & (f[1:] <= 1.1))
        off = np.array(w.com_offsets)
        others = np.delete(off[1:], trunk - 1, axis=0)
        assert np.all(np.abs(others) <= 0.003) and np.all(np.abs(off[trunk, 2]) <= 0.003)
        assert abs(np.hypot(*off[trunk, :2]) - TRUNK_COM_SHIFT) <= 0.003 * np.sqrt(2) + 1e-12
        assert w.sensing.mode == "estimated" and w.contact == "elliptic_noslip"
        assert (w.kp_scale, w.kv_scale) == (1.0, 1.0)
        assert len(sc.pushes) == 1 and sc.pushes[0]["ratio"] == pytest.approx(sc.level)


def test_the_two_sensings_meet_the_same_worlds():
    for base in ("stand-model-error", "walk-model-error"):
        est, oracle = make_suite(base, 4, 1), make_suite(f"{base}-oracle", 4, 1)
        for o, e in zip(oracle, est):
            assert o.world["sensing"] is None and e.world["sensing"]["mode"] == "estimated"
            assert {**o.world, "sensing": None} == {**e.world, "sensing": None}
            assert (o.pattern, o.duration, o.pushes) == (e.pattern, e.duration, e.pushes) and not o.pushes


def test_every_discriminating_suite_simulates_the_realistic_world():
    """Contact elliptic_noslip everywhere; sensing estimated but for the -oracle twins."""
    for name in DISCRIMINATING_SUITES:
        for sc in make_suite(name, 1, 0):
            assert sc.world is not None and sc.world["contact"] == "elliptic_noslip", name
            mode = None if sc.world["sensing"] is None else sc.world["sensing"]["mode"]
            assert mode == (None if name.endswith("-oracle") else "estimated"), name


def test_soft_servo_sustained_and_slope_distributions():
    for sc in make_suite("stand-soft-servo", 3) + make_suite("walk-soft-servo", 3):
        w = WorldSample.from_dict(sc.world)
        assert 0.2 <= w.kp_scale <= 0.5 and w.kv_scale == w.kp_scale
    for sc in make_suite("stand-sustained", 3):
        (p,) = sc.pushes
        assert sc.level in SUSTAINED_LEVELS and 0.2 <= p["duration"] <= 1.0
        w = WorldSample.from_dict(sc.world)  # the nominal robot in the realistic world
        assert w.contact == "elliptic_noslip" and w.sensing.mode == "estimated" and w.mass_factors is None
        assert math.hypot(*p["impulse"][:2]) == pytest.approx(sc.level * p["duration"])
    for sc in make_suite("stand-slope", 3):
        w = WorldSample.from_dict(sc.world)
        assert sc.level in SLOPE_LEVELS and w.tilt_max_deg == sc.level and 2.0 <= w.tilt_rate_deg_s <= 4.0
        assert w.tilting and not sc.pushes and sc.level / w.tilt_rate_deg_s <= sc.duration - 2.0


def test_a_nominal_world_runs_exactly_as_no_world():
    (sc,) = [s for s in make_suite("stand-levels", 1) if s.level == 1.0]
    short = dataclasses.replace(sc, duration=2.5)
    nominal = dataclasses.replace(short, world=WorldSample().as_dict())
    for c in ("open_loop", "cog_jacobian"):
        assert run_episode(c, nominal) == run_episode(c, short)


def test_world_scenarios_reproduce_and_reach_the_env_path():
    sc = dataclasses.replace(make_suite("walk-soft-servo", 1, 0)[0], duration=3.0)
    soft = run_episode("cog_jacobian", sc)
    assert soft == run_episode("cog_jacobian", sc)  # bit for bit
    stiff = run_episode("cog_jacobian", dataclasses.replace(sc, world=None))
    assert soft != stiff  # the world is felt
    # the env path (open loop through BalanceEnv) builds the same world as the analytic path
    assert run_episode("joint_residual", sc) == run_episode("open_loop", sc)


def test_estimated_sensing_changes_what_the_controller_does():
    o = dataclasses.replace(make_suite("stand-model-error-oracle", 1, 0)[0], duration=2.0)
    e = dataclasses.replace(make_suite("stand-model-error", 1, 0)[0], duration=2.0)
    assert run_episode("open_loop", o) == run_episode("open_loop", e)  # open loop ignores its sensor
    assert run_episode("cog_jacobian", o)["max_com_error"] != run_episode("cog_jacobian", e)["max_com_error"]


def test_the_standard_comparison_defaults():
    from balance_env.benchmark import cli
    from balance_env.controllers import CONTROLLERS

    args = cli.build_parser().parse_args(["--no-plots"])
    suites, per_suite, _ = cli._prepare(args)
    assert tuple(suites) == DISCRIMINATING_SUITES
    analytic = list(cli.DEFAULT_ANALYTIC)
    assert analytic[:2] == ["open_loop", "cog_jacobian"] and all(c in CONTROLLERS for c in analytic)
    for s in suites:
        agents = [c for c in per_suite[s] if c.startswith("ppo:")]
        assert per_suite[s][:len(analytic)] == analytic
        assert len(agents) == (s in cli.AGENT_SUITES)
        n = len(make_suite(s, cli.default_episodes(s)))
        assert n >= 40, (s, n)  # enough scenarios for a 0.2 difference to show (see cli.DEFAULT_EPISODES)


def test_add_controllers_extends_every_suite_and_refuses_a_repeat():
    from balance_env.benchmark import cli
    from balance_env.errors import BalanceEnvValueError

    args = cli.build_parser().parse_args(["--no-plots", "--add-controllers", "cog_jacobian_soft,legs_only"])
    _, per_suite, _ = cli._prepare(args)
    assert all(cs[-2:] == ["cog_jacobian_soft", "legs_only"] for cs in per_suite.values())
    assert per_suite["walk-model-push"][:len(cli.DEFAULT_ANALYTIC)] == list(cli.DEFAULT_ANALYTIC)
    with pytest.raises(BalanceEnvValueError, match="cog_jacobian, which suite"):
        cli._prepare(cli.build_parser().parse_args(["--no-plots", "--add-controllers", "cog_jacobian"]))
