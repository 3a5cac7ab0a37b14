"""The environment (zero action), the benchmark runner (both of its paths) and the paper
reproduction give bit-identical trajectories for the same controller, pattern and pushes:
all of them assemble their episode with :func:`balance_env.episode.assemble` and run the
one :class:`Rollout` (that each calls the assembly: tests/test_episode.py).

(The environment against a hand-driven Rollout: tests/test_rollout.py.)"""

import numpy as np
import pytest

from balance_env import paper
from balance_env.benchmark import Scenario, run_episode
from balance_env.env import BalanceEnv
from balance_env.patterns import named_pattern
from balance_env.sim import Push

PUSH = {"start": 0.6, "impulse": [0.9, -0.4, 0.0], "duration": 0.05}
CASES = [  # (pattern, controller, env action mode, duration s)
    ("stand", "cog_jacobian", "residual", 1.5),
    ("stand", "open_loop", "joint_residual", 1.5),
    ("walk", "cog_jacobian", "residual", 1.8),
    ("walk", "open_loop", "joint_residual", 1.8),
]


def _env(pattern, mode, duration):
    env = BalanceEnv(pattern=pattern, action_mode=mode, pushes=None, episode_duration=duration)
    env.reset(seed=0, options={"pushes": [PUSH]})
    zero = np.zeros(env.action_space.shape, np.float32)
    out, done = [], False
    while not done:
        _, _, term, trunc, _ = env.step(zero)
        out.append(env.unwrapped.data.qpos.copy())
        assert not term
        done = trunc
    return np.array(out)


def _runner(controller, pattern, duration):
    sc = Scenario("test", 0, pattern, duration, (dict(PUSH),))
    out = []
    res = run_episode(controller, sc, on_check=lambda sim: out.append(sim.data.qpos.copy()))
    assert not res["fallen"]
    return np.array(out), res


def _paper(spec, controller, pattern, duration):
    out = []
    push = Push(PUSH["start"], tuple(PUSH["impulse"]), PUSH["duration"])
    r = paper.run(spec, named_pattern(spec, pattern), controller, duration, [(push, None)], frames=False,
                  on_check=lambda sim: out.append(sim.data.qpos.copy()))
    assert r["fell_at"] is None
    return np.array(out), r


@pytest.mark.parametrize("pattern, controller, mode, duration", CASES)
def test_env_runner_and_paper_give_the_same_trajectory(spec, pattern, controller, mode, duration):
    env_q = _env(pattern, mode, duration)
    runner_q, res = _runner(controller, pattern, duration)
    paper_q, r = _paper(spec, controller, pattern, duration)
    assert len(env_q) == round(duration / 0.01)
    assert np.array_equal(env_q, runner_q)
    assert np.array_equal(env_q, paper_q)
    # the paper's COG samples (tick 0, 10, ...) are the states the checks saw
    assert len(r["com"]) == len(env_q)
    assert np.max(np.abs(env_q[:, 1] - env_q[0, 1])) > 1e-4  # the push did move the robot
    if controller == "open_loop":  # the runner's other path: the env in joint_residual mode
        env_path_q, env_res = _runner("joint_residual", pattern, duration)
        assert np.array_equal(env_q, env_path_q) and env_res == res


def test_paper_writes_results_and_copies_the_chosen_files_to_docs(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    monkeypatch.chdir(tmp_path)  # the default output folder is relative: results/paper/
    paper.main(["--only", "stand", "--no-video", "--no-strips", "--docs", str(tmp_path / "docs")])
    out = tmp_path / "results" / "paper"
    assert sorted(p.name for p in out.iterdir()) == ["fig6_stand_cog.png", "paper_runs.json"]
    assert sorted(p.name for p in (tmp_path / "docs").iterdir()) == ["fig6_stand_cog.png", "paper_runs.json"]
    assert (tmp_path / "docs" / "paper_runs.json").read_bytes() == (out / "paper_runs.json").read_bytes()
