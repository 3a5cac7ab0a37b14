"""Learning curves (agents/curves.py, scripts/plot_curves.py): resumed CSV segments merge
without counting a step twice, sweeps expand to their seeds, and the zero-action
reference is exactly the evaluation a policy that never moves from zero logs."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from balance_env.agents.config import ConfigError
from balance_env.agents.curves import (
    eval_curve,
    policy_evaluation,
    progress_segments,
    read_progress,
    runs_of,
    steps_to_fall_rate,
    training_budget,
    zero_action_reference,
)

import balance_env

ROOT = Path(__file__).resolve().parents[1]
SUB_ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
HEADER = "time/total_timesteps,rollout/ep_rew_mean,eval/fall_rate\n"


def _csv(path: Path, rows: list[tuple[int, str, str]]) -> None:
    path.write_text(HEADER + "".join(f"{s},{r},{e}\n" for s, r, e in rows))


def test_resumed_segments_merge_without_double_counting(tmp_path):
    _csv(tmp_path / "progress.csv", [(100, "1", ""), (200, "2", "0.5"), (300, "3", ""), (400, "4", "0.4")])
    # resumed from the checkpoint at 250: its first rollout ends at 350
    _csv(tmp_path / "progress_resume1.csv", [(350, "5", ""), (450, "6", "0.3")])
    _csv(tmp_path / "progress_resume2.csv", [(550, "7", "0.2")])
    (tmp_path / "progress_other.csv").write_text(HEADER + "999,9,0.0\n")  # not a segment name
    assert [p.name for p in progress_segments(tmp_path)] == ["progress.csv", "progress_resume1.csv",
                                                             "progress_resume2.csv"]
    data = read_progress(tmp_path)
    assert data["rollout/ep_rew_mean"] == [(100, 1.0), (200, 2.0), (300, 3.0), (350, 5.0), (450, 6.0), (550, 7.0)]
    assert eval_curve(tmp_path) == [(200, 0.5), (450, 0.3), (550, 0.2)]  # 400 belonged to the abandoned run
    assert steps_to_fall_rate(eval_curve(tmp_path), 0.3) == 450
    assert steps_to_fall_rate(eval_curve(tmp_path), 0.1) is None
    # a logged 1 - 0.95 is 0.050000000000000044: it is at 1/20, as the zero action's 1/20 is
    assert steps_to_fall_rate([(100, 0.1), (200, 1 - 0.95)], 1 / 20) == 200
    assert steps_to_fall_rate([(100, 0.1), (200, 0.1)], 1 / 20) is None


def test_training_budget_sums_the_wall_time_of_every_segment(tmp_path):
    head = "time/total_timesteps,time/time_elapsed,eval/fall_rate\n"
    (tmp_path / "progress.csv").write_text(head + "100,10,\n200,21,0.5\n300,33,\n")
    (tmp_path / "progress_resume1.csv").write_text(head + "250,4,\n350,15,0.3\n")  # from the 200 checkpoint
    (tmp_path / "progress_resume2.csv").write_text(head)  # started, killed before its first rollout
    assert training_budget(tmp_path) == {"num_timesteps": 350, "wall_time_s": 48.0, "segments": 2}
    assert training_budget(tmp_path / "missing") == {"num_timesteps": None, "wall_time_s": 0.0, "segments": 0}


def test_runs_of_expands_a_sweep_and_rejects_other_folders(tmp_path):
    (tmp_path / "sweep.yml").write_text("kind: train.py seed sweep\n")
    for s in (2, 0, 10):
        (tmp_path / f"seed_{s}").mkdir()
        (tmp_path / f"seed_{s}" / "config.yml").write_text("{}\n")
    (tmp_path / "seed_x").mkdir()
    (tmp_path / "seed_5").mkdir()  # no config: not a run
    assert [(s, p.name) for s, p in runs_of(tmp_path)] == [(0, "seed_0"), (2, "seed_2"), (10, "seed_10")]
    with pytest.raises(ConfigError, match="neither a train.py run folder"):
        runs_of(tmp_path / "seed_x")


@pytest.fixture(scope="module")
def frozen_run(tmp_path_factory):
    """A PPO run whose learning rate is 0: the zero-initialised policy never moves, so
    every evaluation it logs is the zero action's.  Pushes of up to 2.5 J_cap early in a
    1 s stand episode make some evaluation episodes fall and others not."""
    out = tmp_path_factory.mktemp("frozen") / "run"
    kwargs = {"episode_duration": 1.0,
              "pushes": {"magnitude": [0.5, 2.5], "unit": "jcap", "interval": [0.1, 0.2], "max_pushes": 1}}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "--algo", "ppo", "--env", "balance_env/HOAP1Stand-v2",
         "--action-mode", "posture_offset", "--n-envs", "1", "--timesteps", "512", "--hyperparams", "n_steps=128",
         "batch_size=64", "n_epochs=1", "learning_rate=0.0", "--env-kwargs", json.dumps(kwargs),
         "--eval-freq", "256", "--eval-episodes", "6", "--checkpoint-freq", "0", "--out", str(out),
         "--no-progress", "--verbose", "0"],
        cwd=ROOT, env=SUB_ENV, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    return out


def test_zero_action_reference_is_the_frozen_policys_evaluation(frozen_run):
    curve = eval_curve(frozen_run)
    assert [s for s, _ in curve] == [256, 512]
    ref = zero_action_reference(frozen_run)
    assert ref["episodes"] == 6 and ref["seed"] == yaml.safe_load((frozen_run / "config.yml").read_text())[
        "seeds"]["eval_env"]
    assert 0 < ref["falls"] < 6  # the check can tell a wrong seed or episode count apart
    assert all(rate == ref["fall_rate"] for _, rate in curve)
    other = zero_action_reference(frozen_run, episodes=3)
    assert other["episodes"] == 3 and other["falls"] <= ref["falls"]
    with pytest.raises(ConfigError, match="episodes must be >= 1"):
        zero_action_reference(frozen_run, episodes=0)
    # another controller on the same evaluation env: named, the run's own gives the same
    assert ref["controller"] == "cog_jacobian"
    assert zero_action_reference(frozen_run, controller="cog_jacobian") == ref
    robust = zero_action_reference(frozen_run, controller="cog_jacobian_robust")
    statue = zero_action_reference(frozen_run, controller="open_loop")
    assert robust["controller"] == "cog_jacobian_robust" and statue["controller"] == "open_loop"
    assert robust["episodes"] == statue["episodes"] == 6 and robust["seed"] == statue["seed"] == ref["seed"]
    with pytest.raises(balance_env.BalanceEnvError, match="unknown controller 'magic'; known: open_loop"):
        zero_action_reference(frozen_run, controller="magic")


def test_policy_evaluation_repeats_the_logged_evaluations_of_a_learning_run(tmp_path):
    """A run that learns (the policy, hence the actions, depend on the normalised
    observation): every checkpoint evaluated afterwards gives exactly the episode rewards
    and falls that training's evaluation logged at that step.  The final model is one PPO
    update later than the evaluation logged at the last step (SB3 evaluates during the
    rollout, before the update that ends it), so its evaluation is a new point."""
    out = tmp_path / "run"
    kwargs = {"episode_duration": 1.0,
              "pushes": {"magnitude": [0.5, 2.5], "unit": "jcap", "interval": [0.1, 0.2], "max_pushes": 1}}
    proc = subprocess.run(
        [sys.executable, str(ROOT / "train.py"), "--algo", "ppo", "--env", "balance_env/HOAP1Stand-v2",
         "--action-mode", "posture_offset", "--n-envs", "1", "--timesteps", "384", "--hyperparams", "n_steps=128",
         "batch_size=64", "n_epochs=2", "learning_rate=0.003", "target_kl=null", "--env-kwargs", json.dumps(kwargs),
         "--eval-freq", "128", "--eval-episodes", "4", "--checkpoint-freq", "128", "--out", str(out),
         "--no-progress", "--verbose", "0"],
        cwd=ROOT, env=SUB_ENV, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    logged = np.load(out / "evaluations.npz")
    assert logged["timesteps"].tolist() == [128, 256, 384]
    curve = dict(eval_curve(out))
    for k, step in enumerate(logged["timesteps"].tolist()):
        got = policy_evaluation(out, f"checkpoints/rl_model_{step}_steps.zip")
        assert got["num_timesteps"] == step and got["episodes"] == 4
        assert got["rewards"] == logged["results"][k].tolist()
        assert got["fall_rate"] == pytest.approx(curve[step])
    assert not np.array_equal(logged["results"][0], logged["results"][2])  # the policy moved
    final = policy_evaluation(out)
    assert final["num_timesteps"] == 384 and final["rewards"] != logged["results"][2].tolist()
    assert policy_evaluation(out, episodes=2)["rewards"] == final["rewards"][:2]
    with pytest.raises(ConfigError, match="no model"):
        policy_evaluation(out, "checkpoints/rl_model_999_steps.zip")


def test_plot_curves_script_writes_png_and_json(frozen_run, tmp_path):
    png, js = tmp_path / "c.png", tmp_path / "c.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_curves.py"), f"frozen={frozen_run}",
                           "--out", str(png), "--json", str(js)], cwd=ROOT, env=SUB_ENV, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(js.read_text())
    seed = next(iter(data["frozen"]["seeds"].values()))
    assert seed["curve"] == [[s, r] for s, r in eval_curve(frozen_run)] and seed["final_step"] == 512
    assert png.stat().st_size > 1000 and "frozen seed 0: 2 evaluations" in proc.stdout
    assert "zero_action" not in seed
    # the zero action for the named sources only; an unknown label is an error naming the labels
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_curves.py"), f"frozen={frozen_run}",
                           f"again={frozen_run}", "--reference", "frozen", "--out", str(png), "--json", str(js)],
                          cwd=ROOT, env=SUB_ENV, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(js.read_text())
    ref = data["frozen"]["seeds"]["0"]["zero_action"]
    assert ref == zero_action_reference(frozen_run) and "zero_action" not in data["again"]["seeds"]["0"]
    assert data["frozen"]["seeds"]["0"]["steps_to_zero_action_level"] == 256
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_curves.py"), f"frozen={frozen_run}",
                           "--reference", "nope", "--out", str(png)], cwd=ROOT, env=SUB_ENV, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode != 0 and "no source labelled nope; labels: frozen" in proc.stderr
    # --levels: other controllers on every seed's evaluation env, and the steps to reach them
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_curves.py"), f"frozen={frozen_run}",
                           f"again={frozen_run}", "--levels", "cog_jacobian,open_loop", "--out", str(png), "--json",
                           str(js)], cwd=ROOT, env=SUB_ENV, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(js.read_text())
    seed = data["frozen"]["seeds"]["0"]
    assert data["again"]["seeds"]["0"]["levels"] == seed["levels"]  # the same evaluation env: run once
    assert seed["levels"]["cog_jacobian"] == ref and seed["steps_to_level"]["cog_jacobian"] == 256
    assert seed["levels"]["open_loop"] == zero_action_reference(frozen_run, controller="open_loop")
    assert "cog_jacobian on its walks" in proc.stdout
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "plot_curves.py"), f"frozen={frozen_run}",
                           "--levels", "magic", "--out", str(png)], cwd=ROOT, env=SUB_ENV, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode != 0 and "--levels: unknown controller(s) magic; known: open_loop" in proc.stderr


def _fake_sweep(frozen_run: Path, root: Path, finals: dict[int, float]) -> Path:
    """A sweep folder of copies of the frozen run whose last evaluation reads ``finals``."""
    sweep = root / "sweep"
    sweep.mkdir()
    (sweep / "sweep.yml").write_text("kind: train.py seed sweep\ncommand: train.py --seeds 0,1,2\n")
    for seed, final in finals.items():
        run = sweep / f"seed_{seed}"
        shutil.copytree(frozen_run, run)
        lines = (run / "progress.csv").read_text().splitlines()
        header = lines[0].split(",")
        col = header.index("eval/fall_rate")
        last = max(i for i, ln in enumerate(lines[1:], 1) if ln.split(",")[col])
        cells = lines[last].split(",")
        cells[col] = repr(final)
        lines[last] = ",".join(cells)
        (run / "progress.csv").write_text("\n".join(lines) + "\n")
    return sweep


def test_bundle_agent_takes_the_median_seed_and_loads(frozen_run, tmp_path):
    from balance_env.agents import load_agent

    # the seeds' *logged* last evaluations differ; their final models (the frozen policy)
    # evaluate alike, so the tie goes by seed number: seed 1
    sweep = _fake_sweep(frozen_run, tmp_path, {0: 0.5, 1: 0.1, 2: 0.3})
    dest = tmp_path / "pretrained"
    dest.mkdir()
    cmd = [sys.executable, str(ROOT / "scripts" / "bundle_agent.py"), str(sweep), "--name", "cfg", "--dest", str(dest)]
    proc = subprocess.run(cmd, cwd=ROOT, env=SUB_ENV, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr
    target = dest / "cfg_seed1"
    assert sorted(p.name for p in dest.iterdir()) == ["cfg_seed1"]
    assert {p.name for p in target.iterdir()} == {"model.zip", "vecnormalize.pkl", "config.yml", "result.yml",
                                                  "progress.csv", "training_curves.png", "selection.yml"}
    sel = yaml.safe_load((target / "selection.yml").read_text())
    zero = zero_action_reference(frozen_run)["fall_rate"]
    assert sel["chosen_seed"] == 1 and [r["final_fall_rate"] for r in sel["seeds"]] == [zero] * 3
    assert [r["last_logged_fall_rate"] for r in sel["seeds"]] == [0.5, 0.1, 0.3]
    assert all(r["segments"] == 1 and r["wall_time_s"] > 0 and r["num_timesteps"] == 512 for r in sel["seeds"])
    assert eval_curve(target)[-1] == (512, 0.1)
    agent = load_agent(f"ppo:{target / 'model.zip'}")
    assert agent.action_mode == "posture_offset" and agent.vecnormalize is not None
    again = subprocess.run(cmd, cwd=ROOT, env=SUB_ENV, capture_output=True, text=True, timeout=120)
    assert again.returncode != 0 and "exists; pass --force" in again.stderr

    # the order: (final fall rate, seed); an unfinished seed, or seeds stopped at different steps, are refused
    from importlib import util

    spec = util.spec_from_file_location("bundle_agent", ROOT / "scripts" / "bundle_agent.py")
    mod = util.module_from_spec(spec)
    spec.loader.exec_module(mod)

    def logged(run):  # stands in for the final evaluation: the fake sweeps' last logged rates
        rate = eval_curve(run)[-1][1]
        return {"fall_rate": rate, "falls": round(6 * rate), "episodes": 6}

    assert mod.choose(sweep, evaluate=logged)[0] == 2  # (0.1, s1), (0.3, s2), (0.5, s0): the middle one
    (tmp_path / "t").mkdir()
    tied = _fake_sweep(frozen_run, tmp_path / "t", {0: 0.2, 1: 0.2, 2: 0.4})
    assert mod.choose(tied, evaluate=logged)[0] == 1
    (tied / "seed_1" / "result.yml").write_text("status: completed\nnum_timesteps: 640\n")  # overshot: fine
    assert mod.choose(tied, evaluate=logged)[0] == 1
    (tied / "seed_2" / "result.yml").write_text("status: completed\nnum_timesteps: 256\n")
    with pytest.raises(SystemExit, match="256 steps, short of the run's total 512"):
        mod.choose(tied, evaluate=logged)
    (tied / "seed_2" / "result.yml").write_text("status: completed\nnum_timesteps: 512\n")
    cfg2 = tied / "seed_2" / "config.yml"
    cfg2.write_text(cfg2.read_text().replace("n_timesteps: 512", "n_timesteps: 500"))
    with pytest.raises(SystemExit, match="different totals"):
        mod.choose(tied, evaluate=logged)
    (tied / "seed_0" / "result.yml").write_text("status: interrupted\n")
    with pytest.raises(SystemExit, match="not finished"):
        mod.choose(tied, evaluate=logged)


def test_headline_table_aggregates_seeds_against_both_references(tmp_path):
    """Synthetic episodes: the pure method falls in 20 of 40, the base controller in 10,
    the two seeds of a configuration in 2 and 4 (subsets of the base's falls)."""
    from importlib import util

    spec = util.spec_from_file_location("headline_table", ROOT / "scripts" / "headline_table.py")
    mod = util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    suite = tmp_path / "walk-soft-servo"
    suite.mkdir()
    falls = {"open_loop": set(range(5)), "cog_jacobian": set(range(20)), "cog_jacobian_robust": set(range(10)),
             "ppo:runs/cfg/seed_0/final_model.zip": {0, 1}, "ppo:runs/cfg/seed_1/final_model.zip": {0, 1, 2, 3}}
    with open(suite / "episodes.jsonl", "w") as f:
        for c, fallen in falls.items():
            for i in range(40):
                f.write(json.dumps({"controller": c, "index": i, "level": None, "fallen": i in fallen}) + "\n")
    text, data = mod.table(tmp_path, ["walk-soft-servo"], [("cfg", "ppo:runs/cfg", "cog_jacobian_robust")])
    d = data["walk-soft-servo"]["cfg"]
    assert d["falls"] == [2, 4] and d["n"] == 40
    assert d["vs_pure"]["delta"] == pytest.approx(-0.425) and d["vs_pure"]["p"] < 0.01 and d["target_met"]
    assert d["vs_over"]["delta"] == pytest.approx(-0.175) and d["vs_over"]["delta"] > -0.25
    assert "| walk-soft-servo | 5/40 | 20/40 | 10/40 | 2 / 4 of 40 |" in text
    # the budget of a member is read from its run folder's merged log
    run = tmp_path / "run"
    run.mkdir()
    (run / "progress.csv").write_text("time/total_timesteps,time/time_elapsed\n1000,1800\n2000000,7200\n")
    (run / "progress_resume1.csv").write_text("time/total_timesteps,time/time_elapsed\n2000000,0\n")
    assert mod.member_budget(f"ppo:{run / 'final_model.zip'}") == {"num_timesteps": 2000000, "wall_time_s": 7200.0,
                                                                   "segments": 2}
    assert mod.member_budget("ppo:no/such/run") is None
    assert mod.budget_line("cfg", [f"ppo:{run}"]) == \
        f"cfg training budget: ppo:{run}: 2.00M steps, 2.0 h in 2 segment(s)"
