"""Issue 11 §4: evaluate's inputs that crashed, hung or counted twice.

Each test failed on the code before the fix (see the report of issue 11).  The command
line runs in-process (``evaluate.main``) where it can: faster, and the same code."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import evaluate
from balance_env.benchmark import display_name, make_suite, markdown_table, scenario_hash, summarize
from balance_env.errors import BalanceEnvError

ROOT = Path(__file__).resolve().parents[1]
ONE = ["--suite", "stand-levels", "--episodes", "1", "--workers", "1", "--quiet", "--no-plots"]
BUNDLED = ROOT / "agents" / "pretrained" / "stand_residual_ppo"


def _main(capsys, *args):
    rc = evaluate.main([*ONE, *args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """A finished one-episode-per-level open-loop run (5 episodes)."""
    out = tmp_path_factory.mktemp("done")
    assert evaluate.main([*ONE, "--controllers", "open_loop", "--out", str(out)]) == 0
    return out / "stand-levels"


@pytest.fixture
def run_copy(done, tmp_path):
    shutil.copytree(done, tmp_path / "stand-levels")
    return tmp_path


def _summary(folder):
    s = json.loads((folder / "summary.json").read_text())
    s.pop("wall_s")
    return s


@pytest.mark.parametrize("controllers", ["open_loop,open_loop", "open_loop, cog_jacobian,open_loop"])
def test_duplicate_controllers_are_refused(capsys, tmp_path, controllers):
    rc, _, err = _main(capsys, "--controllers", controllers, "--out", str(tmp_path / "o"))
    assert rc == 2 and "open_loop more than once" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("controllers", ["", " , ", "open_loop,"])
def test_empty_controller_list_is_an_error(capsys, tmp_path, controllers):
    rc, out, err = _main(capsys, "--controllers", controllers, "--out", str(tmp_path / "o"))
    assert rc == 2 and "--controllers" in err and "empty" in err
    assert not (tmp_path / "o").exists() and "| controller |" not in out


def test_episodes_without_manifest_are_not_appended_to(capsys, tmp_path):
    d = tmp_path / "stand-levels"
    d.mkdir()
    ep = d / "episodes.jsonl"
    ep.write_text('{"something": "else"}\n')
    for extra in ((), ("--resume",)):
        rc, _, err = _main(capsys, "--controllers", "open_loop", "--out", str(tmp_path), *extra)
        assert rc == 2 and str(ep) in err and "manifest.json" in err
    assert ep.read_text() == '{"something": "else"}\n' and not (d / "manifest.json").exists()


def _resume(capsys, folder):
    return _main(capsys, "--controllers", "open_loop", "--out", str(folder), "--resume")


def test_resume_refuses_a_duplicated_line(capsys, run_copy, done):
    ep = run_copy / "stand-levels" / "episodes.jsonl"
    lines = ep.read_text().splitlines(keepends=True)
    ep.write_text("".join(lines + [lines[2]]))
    rc, _, err = _resume(capsys, run_copy)
    assert rc == 2 and f"{ep}, line 6" in err and "line 3" in err and "twice" in err
    assert _summary(run_copy / "stand-levels") == _summary(done)  # nothing rewritten


def test_resume_refuses_an_index_outside_the_scenario_list(capsys, run_copy):
    ep = run_copy / "stand-levels" / "episodes.jsonl"
    lines = ep.read_text().splitlines(keepends=True)
    rec = json.loads(lines[-1])
    ep.write_text("".join(lines[:-1]) + json.dumps({**rec, "index": 99}) + "\n")
    rc, _, err = _resume(capsys, run_copy)
    assert rc == 2 and f"{ep}, line 5" in err and "index 99" in err and "0 to 4" in err


def test_resume_refuses_a_record_that_does_not_match_its_scenario(capsys, run_copy):
    ep = run_copy / "stand-levels" / "episodes.jsonl"
    lines = ep.read_text().splitlines(keepends=True)
    rec = json.loads(lines[0])
    ep.write_text(json.dumps({**rec, "level": 1.5}) + "\n" + "".join(lines[1:]))
    rc, _, err = _resume(capsys, run_copy)
    assert rc == 2 and f"{ep}, line 1" in err and "scenario 0" in err


@pytest.mark.parametrize("bad", [b"garbage\n", b"{}\n", b"\xff\xfe\x00\x81\n", b"[1, 2]\n", b'{"index": 1}\n'])
def test_bad_lines_name_the_file_and_line(capsys, run_copy, bad):
    ep = run_copy / "stand-levels" / "episodes.jsonl"
    lines = ep.read_bytes().splitlines(keepends=True)
    ep.write_bytes(b"".join(lines[:2] + [bad] + lines[2:]))
    rc, _, err = _resume(capsys, run_copy)
    assert rc == 2 and f"{ep}, line 3" in err and "Traceback" not in err


def test_a_torn_last_line_is_still_discarded(capsys, run_copy, done):
    ep = run_copy / "stand-levels" / "episodes.jsonl"
    lines = ep.read_text().splitlines(keepends=True)
    ep.write_text("".join(lines[:-1]) + lines[-1][:17])  # a kill mid-write
    rc, _, _ = _resume(capsys, run_copy)
    assert rc == 0 and ep.read_text().count("\n") == 5
    assert sorted(ep.read_text().splitlines()) == sorted((done / "episodes.jsonl").read_text().splitlines())


@pytest.mark.parametrize("text", ["{broken", "", "[]", '{"suite": "stand-levels"}'])
def test_broken_manifest_names_the_file(capsys, run_copy, text):
    m = run_copy / "stand-levels" / "manifest.json"
    m.write_text(text)
    rc, _, err = _resume(capsys, run_copy)
    assert rc == 2 and str(m) in err


def test_resume_refuses_other_library_versions(capsys, run_copy):
    import importlib.metadata
    import platform

    m = run_copy / "stand-levels" / "manifest.json"
    man = json.loads(m.read_text())
    versions = man["versions"]
    assert versions["python"] == platform.python_version()
    for dist in ("mujoco", "numpy", "numba", "torch", "stable-baselines3"):
        assert versions[dist] == importlib.metadata.version(dist)
    man["versions"]["mujoco"] = "3.2.0"
    m.write_text(json.dumps(man))
    rc, _, err = _resume(capsys, run_copy)
    assert rc == 2 and "mujoco 3.2.0 vs" in err and "versions" in err


@pytest.mark.parametrize("old_env", [None, {"version": 0, "ids": ["balance_env/HOAP1Stand-v0",
                                                                    "balance_env/HOAP1Walk-v0"]}])
def test_resume_refuses_another_environment_version(capsys, run_copy, done, old_env):
    import balance_env

    m = run_copy / "stand-levels" / "manifest.json"
    man = json.loads(m.read_text())
    assert man["env"] == {"version": balance_env.ENV_VERSION, "ids": [balance_env.STAND_ID, balance_env.WALK_ID]}
    if old_env is None:  # a first-release manifest records none: version 0
        del man["env"]
    else:
        man["env"] = old_env
    m.write_text(json.dumps(man))
    rc, _, err = _resume(capsys, run_copy)
    assert rc == 2 and "environment version 0" in err and f"version {balance_env.ENV_VERSION}" in err
    assert _summary(run_copy / "stand-levels") == _summary(done)  # nothing rewritten


def test_resume_continues_the_same_run(capsys, run_copy, done):
    ep = run_copy / "stand-levels" / "episodes.jsonl"
    lines = ep.read_text().splitlines(keepends=True)
    ep.write_text("".join(lines[:3]))
    rc, _, _ = _resume(capsys, run_copy)
    assert rc == 0 and _summary(run_copy / "stand-levels") == _summary(done)


def _corrupt_truncated(p):
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _corrupt_member(p):
    data = bytearray(p.read_bytes())
    k = data.find(b"policy.pth") + 200  # inside the first stored member's payload region
    for j in range(k, k + 64):
        data[j] ^= 0xFF
    p.write_bytes(bytes(data))


@pytest.mark.parametrize("corrupt", [_corrupt_truncated, _corrupt_member])
def test_a_corrupt_agent_zip_is_refused_before_anything_runs(capsys, tmp_path, corrupt):
    run = tmp_path / "agent"
    shutil.copytree(BUNDLED, run)
    corrupt(run / "model.zip")
    rc, _, err = _main(capsys, "--controllers", f"open_loop,ppo:{run / 'model.zip'}", "--out", str(tmp_path / "o"))
    assert rc == 2 and str(run / "model.zip") in err
    assert not (tmp_path / "o").exists()  # nothing ran, nothing written


def test_ray_backend_without_ray_writes_nothing(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # "import ray" now fails as if it were not installed
    rc, _, err = _main(capsys, "--controllers", "open_loop", "--out", str(tmp_path), "--backend", "ray")
    assert rc == 2 and "Ray" in err
    assert not (tmp_path / "stand-levels").exists()
    monkeypatch.delitem(sys.modules, "ray")
    rc, _, _ = _main(capsys, "--controllers", "open_loop", "--out", str(tmp_path))
    assert rc == 0  # nothing left behind blocks the next run


def test_sigint_stops_a_background_run_and_keeps_its_episodes(tmp_path):
    """A shell starts background jobs with SIGINT ignored; kill -INT must still stop them."""
    args = [sys.executable, str(ROOT / "evaluate.py"), "--quiet", "--no-plots", "--suite", "stand-levels",
            "--episodes", "4", "--controllers", "open_loop", "--workers", "2", "--out", str(tmp_path)]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    ep = tmp_path / "stand-levels" / "episodes.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and not (ep.exists() and ep.read_text().count("\n") >= 2):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    try:
        _, err = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        pytest.fail("evaluate ignored SIGINT")
    assert proc.returncode == 130 and "--resume" in err and "Traceback" not in err
    complete = ep.read_text().split("\n")[:-1]  # (a line torn by the interrupt would be discarded on --resume)
    assert 2 <= len(complete) < 20
    assert all(json.loads(x)["controller"] == "open_loop" for x in complete)


def test_table_header_says_how_to_read_it(capsys, done):
    text = (done / "summary.md").read_text()
    assert "fall rate [95 % Wilson interval] (n" in text and "critical" in text and "crosses 50 %" in text
    assert str(done) in text
    rc, out, _ = _main(capsys, "--controllers", "open_loop", "--out", str(done.parent), "--resume")
    assert rc == 0 and "fall rate [95 % Wilson interval]" in out and str(done) in out


def test_agent_rows_show_names_not_paths():
    h = "a" * 64
    recs = [{"scenario_hash": h, "controller": c, "index": 0, "level": 1.0, "pattern": "walk", "pushes": [],
             "fallen": False, "max_com_error": 0.0}
            for c in ("ppo:agents/pretrained/walk_residual_ppo_600k/model.zip", "sac:/x/y/best.zip",
                      "ppo:walk_gains_ppo")]
    table = markdown_table(summarize(recs, h), "walk-levels")
    rows = [line.split("|")[1].strip() for line in table.splitlines()[2:]]
    assert sorted(rows) == ["ppo:walk_gains_ppo", "ppo:walk_residual_ppo_600k", "sac:best"]
    assert display_name("cog_jacobian") == "cog_jacobian"


def test_library_errors_are_balance_env_errors(tmp_path):
    from balance_env.benchmark import read_records

    scenarios = make_suite("stand-levels", 1)
    p = tmp_path / "episodes.jsonl"
    p.write_text("nope\n")
    with pytest.raises(BalanceEnvError, match="line 1"):
        read_records(p, scenarios, scenario_hash(scenarios))
    with pytest.raises(ValueError):  # the old except clauses keep working
        read_records(p, scenarios, scenario_hash(scenarios))
    assert os.path.exists(p)


def test_a_model_without_config_needs_its_action_mode(capsys, tmp_path):
    bare = tmp_path / "zoo"
    bare.mkdir()
    shutil.copy(BUNDLED / "model.zip", bare / "model.zip")
    rc, _, err = _main(capsys, "--controllers", f"ppo:{bare / 'model.zip'}", "--out", str(tmp_path / "o"))
    assert rc == 2 and "--agent-action-mode" in err and str(bare / "model.zip") in err
    assert not (tmp_path / "o").exists()
    for bad in (["--agent-action-mode", "wings"], ["--agent-env-kwargs", "{oops"], ["--agent-env-kwargs", "[1]"]):
        rc, _, err = _main(capsys, "--controllers", f"ppo:{bare / 'model.zip'}", "--out", str(tmp_path / "o"), *bad)
        assert rc == 2 and bad[1] in err
    rc, _, err = _main(capsys, "--controllers", "open_loop", "--agent-action-mode", "residual",
                       "--out", str(tmp_path / "o"))
    assert rc == 2 and "apply to agents" in err


def test_any_sb3_model_is_scored_given_its_action_mode_and_env_kwargs(tmp_path):
    """The bundled agent's model and normalisation, without its config.yml (as rl-zoo3 or
    a hand-written script would leave them), scores exactly as the bundled agent."""
    pytest.importorskip("stable_baselines3")
    import yaml

    from balance_env.benchmark import run_episode

    bare = tmp_path / "bare"
    bare.mkdir()
    for f in ("model.zip", "vecnormalize.pkl"):
        shutil.copy(BUNDLED / f, bare / f)
    env_kwargs = yaml.safe_load((BUNDLED / "config.yml").read_text())["env_kwargs"]
    sc = make_suite("stand-levels", 1, seed=2)[3]
    ref = run_episode("ppo:stand_residual_ppo", sc)
    got = run_episode(f"ppo:{bare / 'model.zip'}", sc, action_mode="residual", env_kwargs=env_kwargs)
    assert got == ref
    other = run_episode(f"ppo:{bare / 'model.zip'}", sc, action_mode="residual",
                        env_kwargs={**env_kwargs, "residual_scale": 5e-4})
    assert other != ref  # the env kwargs do reach the environment


def test_resume_refuses_a_retrained_agent_under_the_same_name(tmp_path):
    from balance_env.benchmark.store import ResultsFolder, make_manifest

    scenarios = make_suite("stand-levels", 1)
    h = scenario_hash(scenarios)

    def folder(agents):
        return ResultsFolder(tmp_path / "s", make_manifest("stand-levels", 0, 1, scenarios, h, None, agents), scenarios)

    f = folder({"ppo:a": "1" * 16})
    f.open(resume=False)
    f.append().close()
    with pytest.raises(BalanceEnvError, match="other model files for ppo:a"):
        folder({"ppo:a": "2" * 16}).open(resume=True)
    g = folder({"ppo:b": "3" * 16})  # another agent joins the folder: recorded in the manifest
    g.open(resume=True)
    g.append().close()
    assert json.loads((tmp_path / "s" / "manifest.json").read_text())["agents"] == {"ppo:a": "1" * 16,
                                                                                     "ppo:b": "3" * 16}
    with pytest.raises(BalanceEnvError, match="ppo:b"):
        folder({"ppo:b": "4" * 16}).open(resume=True)
    other = make_manifest("stand-levels", 0, 1, scenarios, h, {"action_mode": "residual", "env_kwargs": None}, {})
    with pytest.raises(BalanceEnvError, match="agent options"):
        ResultsFolder(tmp_path / "s", other, scenarios).open(resume=True)


def test_an_output_path_that_is_a_file_is_an_error(capsys, tmp_path):
    (tmp_path / "f").write_text("x")
    rc, _, err = _main(capsys, "--controllers", "open_loop", "--out", str(tmp_path / "f" / "sub"))
    assert rc == 2 and "is not a folder" in err and "Traceback" not in err


def test_add_controllers_bundled_adds_the_suites_own_pattern_agents(capsys, tmp_path):
    """'bundled' expands per suite: the stand agents to a stand-* suite, the walk agents to
    a walk-* suite, none twice; the comparison lists open loop and the analytic
    controllers before the agents."""
    out = tmp_path / "o"
    rc = evaluate.main(["--suite", "stand-model-error", "--episodes", "1", "--workers", "1", "--no-plots",
                        "--quiet", "--controllers", "cog_jacobian,open_loop", "--add-controllers", "bundled",
                        "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    summary = json.loads((out / "stand-model-error" / "summary.json").read_text())
    agents = [c for c in summary["controllers"] if c.startswith("ppo:")]
    assert agents and all("stand" in a for a in agents)
    from balance_env.benchmark.report import comparison_table
    head = comparison_table({"stand-model-error": summary}).splitlines()[2]
    assert head.index("open_loop") < head.index("cog_jacobian") < head.index(agents[0])
