"""Issue 20, item 9: a non-finite control is a fall, never a survival.

MuJoCo zeroes a NaN/inf/huge control with a warning (``mjWARN_BADCTRL``) and steps on;
before this fix the episode went on with NaN rewards and ended ``is_success=True``.  Each
reproduction below must end the episode as ``sim_unstable`` (terminated, a fall), with
finite rewards and observations, in the env and in the benchmark's analytic path.
"""

import dataclasses
import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import balance_env  # noqa: F401  (registers the ids)
from balance_env.benchmark.runner import run_episode
from balance_env.benchmark.suites import make_suite
from balance_env.controllers import make_controller
from balance_env.patterns import named_pattern
from balance_env.robot import hoap1
from balance_env.rollout import Rollout
from balance_env.sim import Simulation, SimulationUnstable
from balance_env.world import REALISTIC_WORLD, WorldSample

WALK = "balance_env/HOAP1Walk-v2"


def _sensing_world(**sensing):
    return {**REALISTIC_WORLD, "sensing": {**REALISTIC_WORLD["sensing"], **sensing}}


def _ones(n):
    return lambda: np.ones(n, np.float32)


def _minus_ones(n):
    return lambda: -np.ones(n, np.float32)


def _random(n):
    rng = np.random.default_rng(0)
    return lambda: rng.uniform(-1.0, 1.0, n).astype(np.float32)


def _zeros(n):
    return lambda: np.zeros(n, np.float32)


# (env kwargs, the actions) of each reproduction
CASES = {
    "gain_range_extreme": ({"action_mode": "gains", "gain_range": 1e308}, _ones),
    "gain_range_random": ({"action_mode": "gains", "gain_range": 1e308}, _random),  # a new one every step
    "observer_tau": ({"world": _sensing_world(observer="zmp", observer_tau=1e-6)}, _zeros),
    "com_noise": ({"world": _sensing_world(com_noise=1e300)}, _zeros),
    "weight_range": ({"action_mode": "weights", "weight_range": 1e308}, _minus_ones),
}


def _run(kwargs, action_of, steps=200):
    env = gym.make(WALK, **kwargs)
    obs, _ = env.reset(seed=0)
    actions = action_of(env.action_space.shape[0])
    rewards, observations, last = [], [obs], None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy's overflow warnings on the way
        for _ in range(steps):
            obs, r, term, trunc, info = env.step(actions())
            rewards.append(r)
            observations.append(obs)
            last = (term, trunc, info)
            if term or trunc:
                break
    env.close()
    return rewards, observations, last


@pytest.mark.parametrize("case", list(CASES))
def test_a_non_finite_control_ends_the_episode_as_unstable(case):
    kwargs, action_of = CASES[case]
    rewards, observations, (term, trunc, info) = _run(kwargs, action_of)
    assert term and not trunc, f"{case}: the episode went on ({len(rewards)} steps)"
    assert info["sim_unstable"] and info["fallen"] and not info["is_success"]
    assert all(math.isfinite(r) for r in rewards), rewards
    assert all(np.isfinite(o).all() for o in observations)
    assert info["reward_fall"] == rewards[-1] < 0


def test_the_simulation_refuses_a_non_finite_target():
    spec = hoap1()
    for bad in (np.nan, np.inf, -np.inf):
        sim = Simulation(spec)
        target = sim.servo_target
        target[3] = bad
        with pytest.raises(SimulationUnstable):
            sim.step(target)


def test_a_speed_limit_does_not_hide_an_infinite_target():
    """The slew-rate limit clips ``inf - target`` to a finite step: the raw target is checked."""
    spec = hoap1()
    sim = Simulation(spec, world=WorldSample(joint_speed_limit=5.0))
    target = sim.servo_target
    sim.step(target)  # a finite one is fine
    for bad in (np.inf, np.nan):
        target = sim.servo_target
        target[0] = bad
        with pytest.raises(SimulationUnstable):
            sim.step(target)


class _NaNController:
    """A balancer whose output turns NaN at tick ``at``."""

    def __init__(self, inner, at):
        self.inner, self.at, self.n = inner, at, 0

    def reset(self, meas, sample):
        self.n = 0
        return self.inner.reset(meas, sample)

    def step(self, meas, now, nxt, **kw):
        theta, rec = self.inner.step(meas, now, nxt, **kw)
        self.n += 1
        if self.n > self.at:
            theta = np.full_like(theta, np.nan)
        return theta, rec


def test_the_rollout_reports_a_nan_controller_as_unstable():
    spec = hoap1()
    pattern = named_pattern(spec, "stand")
    ro = Rollout(Simulation(spec), _NaNController(make_controller("cog_jacobian", spec), 25), pattern)
    ro.reset()
    res = ro.run(1.0)
    assert res.unstable and res.fell and res.time_of_fall == pytest.approx(0.026)
    ro = Rollout(Simulation(spec), _NaNController(make_controller("cog_jacobian", spec), 25), pattern)
    ro.reset()
    st = ro.advance(10)
    assert not st.unstable
    st = ro.advance(20)
    assert st.unstable and st.fell and st.meas is None


@pytest.mark.parametrize("sensing", [{"observer": "zmp", "observer_tau": 1e-6}, {"com_noise": 1e300}])
def test_the_benchmark_records_a_non_finite_episode_as_a_fall(sensing):
    sc = make_suite("walk-soft-servo", 1, 0)[0]
    world = {**sc.world, "sensing": {**sc.world["sensing"], **sensing}}
    sc = dataclasses.replace(sc, world=world, duration=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        res = run_episode("cog_jacobian", sc)
    assert res["fallen"] and res["sim_unstable"] and res["time_of_fall"] is not None
    assert all(v is None or math.isfinite(v) for k, v in res.items() if isinstance(v, float))


def test_a_finite_episode_is_untouched():
    """The checks add nothing to a finite episode: a zero action's walk ends truncated,
    its rewards all finite and no step flagged."""
    rewards, _, (term, trunc, info) = _run({"episode_duration": 0.5}, _zeros, steps=1000)
    assert trunc and not term and not info["sim_unstable"] and info["is_success"]
    assert len(rewards) == 50 and all(math.isfinite(r) for r in rewards)
