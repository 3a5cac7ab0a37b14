"""An unknown name ends its error with "did you mean 'X'?" when a known one is close
(:func:`balance_env.errors.did_you_mean`, :func:`difflib.get_close_matches`): the env's
enumerated arguments (``action_mode``, ``pattern``, ``controller``, ``render_mode``, an
unknown keyword, the observation extras, the reward terms, a training world, the world's
and the pushes' options, reset options) and evaluate's suites, controllers, bundled
agents, ``--reference``, ``--agent-action-mode`` and ``--suite-seeds`` (issue 20, item 11).
The error keeps its class and its message; nothing is suggested when nothing is close."""

from __future__ import annotations

import gymnasium as gym
import pytest

import balance_env
from balance_env import BalanceEnv
from balance_env.benchmark import cli
from balance_env.errors import BalanceEnvError, BalanceEnvFileError, BalanceEnvTypeError, BalanceEnvValueError
from balance_env.errors import did_you_mean as dym


@pytest.mark.parametrize(("word", "choices", "hint"), [
    ("residul", ["gains", "residual"], "; did you mean 'residual'?"),
    ("Residual", ["gains", "residual"], "; did you mean 'residual'?"),  # case ignored
    ("HOAP1Stand-v2", ["CartPole-v1", "balance_env/HOAP1Stand-v2", "balance_env/HOAP1Walk-v2"],
     "; did you mean 'balance_env/HOAP1Stand-v2'?"),  # the namespace left out
    ("stand_residual_ppo", ["ppo:stand_residual_ppo", "ppo:walk_residual_ppo"],
     "; did you mean 'ppo:stand_residual_ppo'?"),  # the algorithm left out
    ("zzz", ["gains", "residual"], ""),
    ("", ["gains"], ""),
    (3, ["gains"], ""),
])
def test_did_you_mean(word, choices, hint):
    assert dym(word, choices) == hint


def test_an_id_without_its_namespace_is_found_in_the_registry():
    assert dym("HOAP1Stand-v2", gym.registry) == f"; did you mean {balance_env.STAND_ID!r}?"
    assert dym("balance_env/HOAP1Wlak-v2", gym.registry) == f"; did you mean {balance_env.WALK_ID!r}?"


# ------------------------------------------------------------------ the env's arguments
@pytest.mark.parametrize(("kwargs", "cls", "meant"), [
    ({"action_mode": "residul"}, BalanceEnvValueError, "residual"),
    ({"action_mode": "Gains"}, BalanceEnvValueError, "gains"),
    ({"action_mode": "joint_ofset"}, BalanceEnvValueError, "joint_offset"),
    ({"pattern": "wlak"}, BalanceEnvValueError, "walk"),
    ({"controller": "cog_jacobain"}, BalanceEnvValueError, "cog_jacobian"),
    ({"render_mode": "rgb_arary"}, BalanceEnvValueError, "rgb_array"),
    ({"episode_duraton": 3.0}, BalanceEnvTypeError, "episode_duration"),
    ({"observation_extras": ("com_sole", "cog_d")}, BalanceEnvValueError, "cog_dx"),
    ({"reward_weights": {"alve": 1.0}}, BalanceEnvValueError, "alive"),
    ({"world": "nomnal"}, BalanceEnvValueError, "nominal"),
    ({"world": {"mass_scal": 0.1}}, BalanceEnvValueError, "mass_scale"),
    ({"world": {"contact": "eliptic"}}, BalanceEnvValueError, "elliptic"),
    ({"world": {"sensing": {"mode": "estimatd"}}}, BalanceEnvValueError, "estimated"),
    ({"pushes": {"unit": "jcp"}}, BalanceEnvValueError, "jcap"),
    ({"pushes": {"magnitud": [0.1, 0.2]}}, BalanceEnvValueError, "magnitude"),
])
def test_env_arguments_suggest_the_close_name(kwargs, cls, meant):
    with pytest.raises(cls) as info:
        BalanceEnv(**kwargs)
    assert type(info.value) is cls
    assert str(info.value).endswith(f"; did you mean {meant!r}?"), str(info.value)


def test_gym_make_passes_the_suggestion_on():
    with pytest.raises(BalanceEnvValueError, match=r"unknown action_mode 'residul'.*; did you mean 'residual'\?$"):
        gym.make(balance_env.STAND_ID, action_mode="residul")


def test_reset_options_suggest_the_close_name():
    env = BalanceEnv(pushes=None)
    with pytest.raises(BalanceEnvValueError, match=r"unknown reset option\(s\) \['pushs'\].*did you mean 'pushes'\?$"):
        env.reset(seed=0, options={"pushs": []})


@pytest.mark.parametrize("kwargs", [{"action_mode": "zzz"}, {"pattern": "run"}, {"world": {"qqq": 1}},
                                    {"observation_extras": ("xyz",)}])
def test_nothing_close_nothing_suggested(kwargs):
    with pytest.raises(BalanceEnvError) as info:
        BalanceEnv(**kwargs)
    assert "did you mean" not in str(info.value)


# ------------------------------------------------------------------ evaluate
def _error(argv, tmp_path, capsys) -> str:
    assert cli.main(["--no-plots", "--quiet", "--out", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("balance-evaluate: error: ") and "\n" not in err, err
    assert not any(tmp_path.iterdir())  # refused before anything is written
    return err


@pytest.mark.parametrize(("argv", "meant"), [
    (["--suite", "stand-level"], "stand-levels"),
    (["--suite", "stand-levels,walk-model-pushes"], "walk-model-push"),
    (["--controllers", "cog_jacobain"], "cog_jacobian"),
    (["--controllers", "open_loop,Cog_Jacobian_Robust"], "cog_jacobian_robust"),
    (["--controllers", "open_loop", "--add-controllers", "bundeld"], "bundled"),
    (["--controllers", "open_loop", "--reference", "open_lop"], "open_loop"),
    (["--controllers", "ppo:runs/x.zip", "--agent-action-mode", "residul"], "residual"),
    (["--suite-seeds", "reportng"], "reporting"),
])
def test_evaluate_suggests_the_close_name(argv, meant, tmp_path, capsys):
    assert _error(argv, tmp_path, capsys).endswith(f"; did you mean {meant!r}?")


@pytest.mark.parametrize(("controller", "meant"), [
    ("ppo:walk_posture_ofset_ppo_seed0", "ppo:walk_posture_offset_ppo_seed0"),  # a bundled agent, misspelt
    ("stand_residual_ppo", "ppo:stand_residual_ppo"),  # no algorithm
])
def test_evaluate_suggests_the_bundled_agent(controller, meant, tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from balance_env.benchmark.runner import bundled_controllers

    if meant not in bundled_controllers():
        pytest.skip(f"{meant} is not bundled")
    assert _error(["--controllers", controller], tmp_path, capsys).endswith(f"; did you mean {meant!r}?")


def test_the_error_keeps_its_class():
    pytest.importorskip("stable_baselines3")
    with pytest.raises(BalanceEnvFileError, match=r"agent file not found.*did you mean 'ppo:stand_residual_ppo'\?$"):
        cli._check_controller("ppo:stand_residual_pp", None)
    with pytest.raises(FileNotFoundError):
        cli._check_controller("ppo:stand_residual_pp", None)


@pytest.mark.parametrize("controller", ["ppo:runs/stand_residual_ppo/model.zip", "ppo:stand_residual_ppo.zip",
                                        "qqq_zzz"])
def test_a_path_or_nothing_close_is_not_guessed(controller, tmp_path, capsys):
    assert "did you mean" not in _error(["--controllers", controller], tmp_path, capsys)
