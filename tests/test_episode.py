"""One episode assembly (balance_env.episode): the env, the runner (both paths) and the
paper's runs assemble their episodes with it; legacy options become a WorldSample at the
edge; the world's sensor noise is the sample's reading noise, added by the sensor.
(That the trajectories are the same as before: tests/test_golden.py,
tests/test_paths_identical.py.)"""

from __future__ import annotations

import numpy as np
import pytest

import balance_env.benchmark.runner as runner
import balance_env.env as env_module
import balance_env.paper as paper
from balance_env import episode
from balance_env.benchmark import Scenario, run_episode
from balance_env.env import BalanceEnv
from balance_env.errors import BalanceEnvValueError
from balance_env.patterns import named_pattern
from balance_env.sensing import SensingConfig, Sensor, add_reading_noise
from balance_env.sensors import Measurement
from balance_env.sim import Push, Simulation
from balance_env.world import WorldConfig, WorldSample, build_model, legacy_world, world_model

PUSH = {"start": 0.1, "impulse": [0.5, 0.2, 0.0], "duration": 0.05}


@pytest.fixture
def calls(monkeypatch):
    """Every call of episode.assemble by the env, the runner and the paper: (caller, world)."""
    seen = []

    def spy(name):
        def wrapped(spec, pattern, controller, world=None, **kw):
            seen.append((name, world))
            return episode.assemble(spec, pattern, controller, world, **kw)
        return wrapped

    for module, name in ((env_module, "env"), (runner, "runner"), (paper, "paper")):
        monkeypatch.setattr(module, "assemble", spy(name))
    return seen


def test_the_env_the_runner_and_the_paper_assemble_with_it(spec, calls):
    BalanceEnv(pushes=None, episode_duration=0.05).reset(seed=0)
    sc = Scenario("test", 0, "stand", 0.2, (dict(PUSH),))
    run_episode("cog_jacobian", sc)
    run_episode("joint_residual", sc)  # through the env
    paper.run(spec, named_pattern(spec, "stand"), "open_loop", 0.1, [], frames=False)
    assert [c for c, _ in calls] == ["env", "runner", "env", "paper"]
    assert all(isinstance(w, WorldSample) for _, w in calls[:3]) and calls[3][1] is None


def test_legacy_options_become_a_world_sample(spec):
    f = np.ones(spec.template.nbody)
    f[spec.trunk_body_id] = 0.8
    off = (0.01, 0.0, -0.002)
    sample = legacy_world(spec, mass_factors=tuple(f), trunk_com_offset=off)
    assert sample == WorldConfig().draw(spec, None, mass_factors=f, trunk_com_offset=off)
    assert sample.mass_factors == tuple(f) and sample.com_offsets[spec.trunk_body_id] == off
    assert sample.sensing is None and sample.reading_noise is None
    a, b = world_model(spec, mass_factors=f, trunk_com_offset=off), build_model(spec, sample)
    assert np.array_equal(a.body_mass, b.body_mass) and np.array_equal(a.body_ipos, b.body_ipos)
    assert legacy_world(spec) == WorldSample()
    sc = Scenario("test", 0, "stand", 0.2, (dict(PUSH),), mass_factors=tuple(f), trunk_com_offset=off)
    assert runner.scenario_world(sc, spec) == sample


def test_world_sim_is_the_runners(spec):
    world = {"kp_scale": 0.5, "sensing": {"mode": "estimated", "com_noise": 1e-4}}
    sc = Scenario("test", 3, "stand", 0.2, (dict(PUSH),), world=world)
    sim, sensor = runner._world_sim(sc, spec)
    assert isinstance(sensor, Sensor) and sensor.config.mode == "estimated" and sensor.reading_noise is None
    assert sim.world == WorldSample.from_dict(world)
    assert runner._world_sim(Scenario("test", 0, "stand", 0.2, ()), spec)[1] is None


def test_assemble_gives_the_parts_and_schedules_the_pushes(spec):
    pattern = named_pattern(spec, "stand")
    ep = episode.assemble(spec, pattern, "cog_jacobian", {"kp_scale": 0.8},
                          scripted=[Push(0.1, (0.4, 0.0, 0.0)), (Push(0.2, (0.0, 0.3, 0.0)), None)],
                          check_period=5)
    assert ep.world == WorldSample(kp_scale=0.8, kv_scale=1.0) and ep.sensor is None
    assert ep.rollout.sim is ep.sim and ep.rollout.controller is ep.controller and ep.rollout.check_period == 5
    assert len(ep.sim._pushes) == 2 and ep.rollout.push_log == []
    ep.rollout.reset()
    assert not ep.rollout.run(0.3).fell


# ---------------------------------------------------------------------- reading noise
def test_reading_noise_is_a_field_of_the_sample(spec):
    cfg = WorldConfig(com_noise=1e-3, joint_noise=1e-4)
    sample = cfg.draw(spec)
    assert sample.reading_noise == (1e-3, 0.0, 1e-4)
    assert sample.as_dict()["reading_noise"] == [1e-3, 0.0, 1e-4]
    assert WorldSample.from_dict(sample.as_dict()) == sample
    assert "reading_noise" not in WorldSample().as_dict()  # worlds without it keep their dict and hash
    assert WorldSample(reading_noise=(0.0, 0.0, 0.0)).reading_noise is None
    assert not sample.nominal and sample.nominal_model
    m = build_model(spec, sample)
    assert np.array_equal(m.body_mass, spec.template.body_mass)
    with pytest.raises(BalanceEnvValueError, match="reading_noise must be 3 standard deviations >= 0"):
        WorldSample(reading_noise=(-1e-3, 0.0, 0.0))
    with pytest.raises(BalanceEnvValueError, match="reading_noise must be 3 finite numbers"):
        WorldSample(reading_noise=(1e-3, 0.0))


def test_add_reading_noise_draws_com_then_zmp_then_joints(spec):
    meas = Simulation(spec).measure()
    got = add_reading_noise(meas, (1e-3, 2e-3, 3e-4), np.random.default_rng(7))
    r = np.random.default_rng(7)
    np.testing.assert_array_equal(got.com, meas.com + r.normal(0.0, 1e-3, 3))
    np.testing.assert_array_equal(got.zmp, meas.zmp + r.normal(0.0, 2e-3, 3))
    np.testing.assert_array_equal(got.theta, meas.theta + r.normal(0.0, 3e-4, meas.theta.shape))
    only = add_reading_noise(meas, (0.0, 0.0, 1e-4), np.random.default_rng(7))
    assert only.com is meas.com and only.zmp is meas.zmp
    np.testing.assert_array_equal(only.theta, meas.theta + np.random.default_rng(7).normal(0.0, 1e-4, meas.theta.shape))


def test_the_sensor_adds_reading_noise_to_every_reading(spec):
    sim = Simulation(spec)
    sensor = Sensor(spec, SensingConfig(), None, reading_noise=(1e-3, 0.0, 0.0), reading_rng=np.random.default_rng(1))
    a, b = sensor(sim), sensor(sim)  # the same tick: two readings, two draws
    assert not np.array_equal(a.com, b.com) and np.array_equal(a.theta, b.theta)
    with pytest.raises(BalanceEnvValueError, match="needs a reading_rng"):
        Sensor(spec, sensor.config, None, reading_noise=(1e-3, 0.0, 0.0))


def _reading_log(env, steps, **reset):
    env.reset(**reset)
    seen = []
    for _ in range(steps):
        env.step(np.zeros(env.action_space.shape))
        seen.append(env.rollout.last_record.com_ref.copy())
    return np.array(seen), env.unwrapped.data.qpos.copy()


def test_the_envs_world_noise_reads_a_given_world_too_and_the_sample_replays_it():
    noisy = BalanceEnv(pushes=None, world={"com_noise": 2e-4, "zmp_noise": 1e-3})
    _, info = noisy.reset(seed=3)
    assert info["world"]["reading_noise"] == [2e-4, 1e-3, 0.0]
    assert isinstance(noisy.sensor, Sensor) and noisy.sensor.config.exact
    a = _reading_log(noisy, 20, seed=3)
    # a given world without noise: the env's own noise reads it (as the env's draw does)
    b = _reading_log(noisy, 20, seed=3, options={"world": WorldSample()})
    assert np.array_equal(a[1], b[1])
    # the drawn sample, noise included, replays in an env without noise
    c = _reading_log(BalanceEnv(pushes=None), 20, seed=3, options={"world": info["world"]})
    assert np.array_equal(a[1], c[1])
    quiet = _reading_log(BalanceEnv(pushes=None), 20, seed=3)
    assert not np.array_equal(a[1], quiet[1])


def test_measurement_type_is_unchanged(spec):
    ep = episode.assemble(spec, named_pattern(spec, "stand"), "open_loop",
                          WorldSample(reading_noise=(1e-4, 0.0, 0.0)), reading_rng=np.random.default_rng(0))
    assert isinstance(ep.rollout.reset(), Measurement)
