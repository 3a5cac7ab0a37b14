"""Training-time domain randomisation: world mixtures, trunk COM shift, one push per episode."""

import numpy as np
import pytest

import balance_env
from balance_env.env import BalanceEnv
from balance_env.patterns import named_pattern
from balance_env.pushes import PushConfig, PushGenerator
from balance_env.randomization import TRAINING_WORLDS, WorldMixture, training_world
from balance_env.world import REALISTIC_WORLD, WorldConfig


def test_trunk_com_shift_is_horizontal_of_the_given_size_in_every_direction(spec):
    cfg = WorldConfig(trunk_com_shift=0.025)
    rng = np.random.default_rng(0)
    angles = []
    for _ in range(200):
        off = np.array(cfg.draw(spec, rng).com_offsets[spec.trunk_body_id])
        assert off[2] == 0.0 and abs(np.hypot(off[0], off[1]) - 0.025) < 1e-15
        angles.append(np.arctan2(off[1], off[0]))
    hist, _ = np.histogram(angles, bins=4, range=(-np.pi, np.pi))
    assert hist.min() > 30  # uniform enough over the four quadrants


def test_trunk_com_shift_draws_last_so_other_draws_are_unchanged(spec):
    base = {"mass_scale": 0.1, "kp_scale": (0.5, 1.0)}
    a = WorldConfig(**base).draw(spec, np.random.default_rng(3))
    b = WorldConfig(**base, trunk_com_shift=0.02).draw(spec, np.random.default_rng(3))
    assert a.mass_factors == b.mass_factors and a.kp_scale == b.kp_scale


def test_mixture_picks_components_by_weight_and_a_single_one_draws_nothing_extra(spec):
    mix = WorldMixture.coerce({"components": [{"kp_scale": 0.3}, {"kp_scale": 0.7}], "weights": [3, 1]})
    rng = np.random.default_rng(0)
    picks = [mix.draw(spec, rng).kp_scale for _ in range(2000)]
    assert abs(np.mean(np.array(picks) == 0.3) - 0.75) < 0.03
    one = WorldMixture.coerce([{"mass_scale": 0.1}])
    r1, r2 = np.random.default_rng(5), np.random.default_rng(5)
    assert one.draw(spec, r1) == WorldConfig(mass_scale=0.1).draw(spec, r2)


def test_training_worlds_are_realistic_and_the_env_takes_them_by_name():
    for name in TRAINING_WORLDS:
        for comp in training_world(name).components:
            assert comp.contact == REALISTIC_WORLD["contact"] and comp.sensing.mode == "estimated"
    env = BalanceEnv(world="model_error", pushes=None)
    _, info = env.reset(seed=1)
    off = np.array(info["world"]["com_offsets"][env.spec_robot.trunk_body_id])
    assert 0.019 < np.hypot(off[0], off[1]) < 0.031  # 25 mm plus the ±3 mm link offset
    _, info2 = env.reset(seed=1)
    assert info2["world"] == info["world"]  # same seed, same world


@pytest.mark.parametrize("world, match", [
    ("nope", r"unknown training world 'nope'; known: model_error"),
    ([], "non-empty list"),
    ({"components": [{}], "weights": [0]}, "positive finite"),
    ({"components": [{}], "oops": 1}, r"unknown world mixture key\(s\) \['oops'\]"),
    ([{"mass": 1}], r"mass"),
])
def test_bad_mixtures_are_refused(world, match):
    with pytest.raises(balance_env.BalanceEnvError, match=match):
        BalanceEnv(world=world)


def test_max_pushes_limits_the_pushes_per_episode(spec):
    pat = named_pattern(spec, "stand")
    gen = PushGenerator(spec, pat, PushConfig(interval=(0.1, 0.2), max_pushes=2), np.random.default_rng(0))
    assert len(gen.due(5.0)) == 2 and gen.due(10.0) == []
    unlimited = PushGenerator(spec, pat, PushConfig(interval=(0.1, 0.2)), np.random.default_rng(0))
    assert len(unlimited.due(5.0)) > 20
    for bad in (0, -1, 1.5, True):
        with pytest.raises(balance_env.BalanceEnvError, match="max_pushes must be None or a positive integer"):
            PushConfig(max_pushes=bad)
