"""Issue 6: benchmark suites, statistics, evaluate.py's reliability (issue 11's input checks:
test_evaluate_inputs.py)."""

import json
import math
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import binomtest

from balance_env.benchmark import (
    SUITES,
    bundled_controllers,
    critical_level,
    make_suite,
    markdown_table,
    run_episode,
    scenario_hash,
    summarize,
    wilson_interval,
)

ROOT = Path(__file__).resolve().parents[1]


def _evaluate(*args, check=True, **kw):
    return subprocess.run([sys.executable, str(ROOT / "evaluate.py"), "--quiet", "--no-plots", *args],
                          capture_output=True, text=True, check=check, cwd=ROOT, **kw)


def _summary(out, suite):
    s = json.loads((Path(out) / suite / "summary.json").read_text())
    s.pop("wall_s")
    return s


@pytest.mark.parametrize("suite", ["stand-levels", "stand-random"])
def test_suites_are_deterministic_lists(suite):
    a, b = make_suite(suite, 3, seed=7), make_suite(suite, 3, seed=7)
    assert scenario_hash(a) == scenario_hash(b)
    assert scenario_hash(make_suite(suite, 3, seed=8)) != scenario_hash(a)
    for sc in a:
        for p in sc.pushes:
            assert math.hypot(*p["impulse"][:2]) == pytest.approx(p["magnitude"])
            assert p["ratio"] == pytest.approx(p["magnitude"] / p["j_cap"])


def test_stand_levels_are_fractions_of_j_cap():
    suite = make_suite("stand-levels", 2, seed=0)
    assert len(suite) == 10
    for sc in suite:
        (p,) = sc.pushes
        assert p["ratio"] == pytest.approx(sc.level)
        assert 1.0 <= p["start"] <= 2.0 and sc.duration == 5.0


def test_unknown_suite_and_controller_errors():
    with pytest.raises(ValueError, match="'nope'.*stand-levels"):
        make_suite("nope", 1)
    r = _evaluate("--controllers", "open_loop,wizard", "--out", "/tmp/never", check=False)
    assert r.returncode == 2 and "wizard" in r.stderr and "cog_jacobian" in r.stderr
    r = _evaluate("--controllers", "ppo:/no/such/model.zip", "--out", "/tmp/never", check=False)
    assert r.returncode == 2 and "/no/such/model.zip" in r.stderr


def test_wilson_interval_and_summary_on_a_fake_result_set():
    h = "f" * 64
    recs = []
    for level, falls in ((0.5, 0), (1.0, 3), (1.5, 8)):
        for k in range(10):
            recs.append({"scenario_hash": h, "controller": "c", "index": len(recs), "level": level,
                         "pattern": "stand", "pushes": [], "fallen": k < falls, "max_com_error": 0.0})
    s = summarize(recs, h)
    rows = s["controllers"]["c"]["levels"]
    assert [r["fall_rate"] for r in rows] == [0.0, 0.3, 0.8]
    for r, falls in zip(rows, (0, 3, 8)):
        ci = binomtest(falls, 10).proportion_ci(method="wilson")
        assert r["ci95"] == pytest.approx([ci.low, ci.high], abs=1e-12)
    # hand-computed Wilson interval for 3/10 (z = 1.959964)
    z, n, p = 1.959963984540054, 10, 0.3
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert wilson_interval(3, 10) == pytest.approx((centre - half, centre + half), abs=1e-12)
    # 50 % is crossed between 1.0 (0.3) and 1.5 (0.8): 1.0 + 0.2 / 0.5 * 0.5 = 1.2
    assert s["controllers"]["c"]["critical_level"] == pytest.approx(1.2)
    assert critical_level([1, 2], [0.1, 0.2]) is None
    assert critical_level([1, 2], [0.6, 0.9]) == 1
    assert "0.30 [" in markdown_table(s, "stand-levels")
    with pytest.raises(ValueError, match="different scenario lists"):
        summarize(recs + [{**recs[0], "scenario_hash": "0" * 64}], h)


def test_open_loop_and_zero_joint_residual_agree():
    """Two code paths (the plain simulation and the environment in pure-RL mode with a
    zero action) give the same episode, to the bit."""
    sc = make_suite("stand-levels", 1, seed=3)[3]
    a = run_episode("open_loop", sc)
    b = run_episode("joint_residual", sc)
    assert a == b


def test_repeat_and_workers_give_identical_results(tmp_path):
    args = ["--suite", "stand-levels", "--episodes", "1", "--controllers", "open_loop,cog_jacobian"]
    _evaluate(*args, "--out", str(tmp_path / "w1"), "--workers", "1")
    _evaluate(*args, "--out", str(tmp_path / "w2"), "--workers", "2")
    _evaluate(*args, "--out", str(tmp_path / "w1b"), "--workers", "1")
    s1 = _summary(tmp_path / "w1", "stand-levels")
    assert s1 == _summary(tmp_path / "w2", "stand-levels") == _summary(tmp_path / "w1b", "stand-levels")

    def lines(p):
        return sorted((tmp_path / p / "stand-levels" / "episodes.jsonl").read_text().splitlines())

    assert lines("w1") == lines("w2") == lines("w1b")
    recs = [json.loads(x) for x in lines("w1")]
    assert {r["scenario_hash"] for r in recs} == {s1["scenario_hash"]}
    for c in ("open_loop", "cog_jacobian"):  # the same scenarios for every controller
        assert sorted(r["index"] for r in recs if r["controller"] == c) == list(range(5))
    for key in ("fallen", "time_of_fall", "max_com_error", "min_zmp_margin", "peak_joint_torque"):
        assert key in recs[0]
    # the same folder with another scenario list refuses to mix
    r = _evaluate("--suite", "stand-levels", "--episodes", "2", "--controllers", "open_loop",
                  "--out", str(tmp_path / "w1"), "--resume", check=False)
    assert r.returncode != 0 and "another scenario list" in (r.stderr + r.stdout)


def test_interrupted_run_resumes_to_the_same_summary(tmp_path):
    args = ["--suite", "stand-levels", "--episodes", "2", "--controllers", "open_loop", "--workers", "1"]
    full = tmp_path / "full"
    _evaluate(*args, "--out", str(full))
    part = tmp_path / "part"
    proc = subprocess.Popen([sys.executable, str(ROOT / "evaluate.py"), "--quiet", "--no-plots", *args,
                             "--out", str(part)], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ep = part / "stand-levels" / "episodes.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline:
        if ep.exists() and ep.read_text().count("\n") >= 3:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    n_done = ep.read_text().count("\n")
    assert 3 <= n_done < 10, "the run should have been killed mid-way"
    with open(ep, "a") as f:  # a torn last line, as a crash mid-write would leave
        f.write('{"scenario_hash": "tor')
    assert not (part / "stand-levels" / "summary.json").exists()
    r = _evaluate(*args, "--out", str(part), check=False)
    assert r.returncode != 0 and "--resume" in (r.stderr + r.stdout)  # never overwrites silently
    _evaluate(*args, "--out", str(part), "--resume")
    assert _summary(part, "stand-levels") == _summary(full, "stand-levels")
    assert ep.read_text().count("\n") == 10


def test_all_suites_generate():
    for name in SUITES:
        if name.startswith("walk") or name == "envelope":
            pytest.importorskip("balance_env.walking")
        suite = make_suite(name, 1, seed=0)
        assert suite and len({s.index for s in suite}) == len(suite)
        if name == "walk-mismatch":
            f = np.array(suite[0].mass_factors)
            assert np.all((f >= 0.9) & (f <= 1.1)) and max(abs(x) for x in suite[0].trunk_com_offset) <= 0.01


def test_ray_backend_gives_the_same_summary(tmp_path):
    pytest.importorskip("ray")
    args = ["--suite", "stand-levels", "--episodes", "1", "--controllers", "open_loop", "--workers", "2"]
    _evaluate(*args, "--out", str(tmp_path / "proc"))
    _evaluate(*args, "--out", str(tmp_path / "ray"), "--backend", "ray", timeout=600)
    assert _summary(tmp_path / "proc", "stand-levels") == _summary(tmp_path / "ray", "stand-levels")


def test_bundled_agents_load_and_run():
    """Every bundled agent loads (model + normalisation + config) and runs one benchmark
    episode of its own pattern through the benchmark's runner."""
    stand = bundled_controllers("stand-levels")
    walk = bundled_controllers("walk-levels")
    assert stand and walk, "the repository bundles trained agents"
    sc_stand = make_suite("stand-levels", 1, seed=0)[0]
    for agent in stand:
        res = run_episode(agent, sc_stand)
        assert set(res) >= {"fallen", "max_com_error", "peak_joint_torque"}
        assert res["fallen"] is False  # a 0.5 J_cap push, which the pure method also survives
    pytest.importorskip("balance_env.walking")
    sc_walk = make_suite("walk-levels", 1, seed=0)[0]
    for agent in walk:
        res = run_episode(agent, sc_walk)
        assert isinstance(res["fallen"], bool)
