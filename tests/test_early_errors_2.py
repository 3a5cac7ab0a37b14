"""Issue 20 items 10 and 11, the rest: every error clear and early, agent warnings once.

Each test here fails on the code before the fix:

1. a full disk (``ENOSPC``) while evaluate writes a record or the manifest, or train a
   checkpoint, was a raw ``OSError`` traceback (twice: the failed flush failed again when
   the file was closed, and train's ``result.yml`` on top of the checkpoint's);
2. a string in a record field was "does not match its digest" (a hand edit: the field not
   named) or, with a valid digest (a foreign writer), accepted and a ``TypeError`` later;
3. a ``sac:`` name for a PPO model or a damaged model zip failed after the manifest and
   the reference's episodes were written;
4. a plain SB3 model of the ``-v2`` ids (no ``config.yml``) was run with the 69-value
   observation instead of 82, after the other controllers' episodes, as a traceback;
5. agent warnings were repeated once per episode (and per worker).

Small and fast: tiny PPO models, a 0.5 s toy suite, stubbed episodes where no physics is
needed.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import warnings
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from balance_env.agents import train
from stable_baselines3 import PPO
from stable_baselines3.common.base_class import BaseAlgorithm

import balance_env
from balance_env import fileio
from balance_env.benchmark import cli
from balance_env.benchmark.runner import run_episode
from balance_env.benchmark.store import (
    DIGEST_KEY,
    ResultsFolder,
    make_manifest,
    read_records,
    record_digest,
)
from balance_env.benchmark.suites import Scenario, Suite, make_suite, register_suite, scenario_hash, unregister_suite
from balance_env.errors import BalanceEnvValueError
from balance_env.fileio import BalanceEnvWriteError, atomic_file, atomic_write
from balance_env.policies import register_policy_loader, unregister_policy_loader

ROOT = Path(__file__).resolve().parents[1]
BUNDLED = ROOT / "agents" / "pretrained" / "stand_residual_ppo"
STAND = balance_env.STAND_ID
QUICK = ["--no-plots", "--quiet"]
STUB_SUITE = "stand-model-error"


def _main(capsys, *args) -> tuple[int, str]:
    rc = cli.main([*QUICK, *args])
    return rc, capsys.readouterr().err


def _files(root: Path) -> list[str]:
    return sorted(p.relative_to(root).as_posix() for p in root.rglob("*") if p.is_file()) if root.exists() else []


def _chain(exc: BaseException) -> list[BaseException]:
    out = []
    while exc is not None and exc not in out:
        out.append(exc)
        exc = exc.__cause__ or exc.__context__
    return out


# ------------------------------------------------------------------ fixtures: a toy suite, tiny models
def _toy_builder(name, episodes, spec, rng):
    """Standing 0.5 s: no push, then ``episodes`` small pushes."""
    out = [Scenario(name, 0, "stand", 0.5, (), None)]
    for _ in range(episodes):
        d = float(rng.uniform(0.0, 2 * np.pi))
        push = {"start": 0.2, "impulse": [0.2 * np.cos(d), 0.2 * np.sin(d), 0.0], "duration": 0.05, "direction": d}
        out.append(Scenario(name, len(out), "stand", 0.5, (push,), 0.2))
    return out


TOY = Suite("early-toy-stand", 9020, "stand", _toy_builder, level_unit="N·s", default_episodes=2)


@pytest.fixture
def toy():
    register_suite(TOY)
    try:
        yield TOY.name
    finally:
        unregister_suite(TOY.name)


def _tiny_ppo(path: Path, **env_kwargs) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    env = gym.make(STAND, action_mode="residual", **env_kwargs)
    PPO("MlpPolicy", env, policy_kwargs={"net_arch": [8]}, n_steps=64, batch_size=64, seed=0).save(path)
    env.close()
    return path


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    """Plain SB3 models saved without a config.yml: ``v2`` (the -v2 ids' 82 observations),
    ``odd`` (observation_extras=["com_sole"]: 72, no registered layout)."""
    d = tmp_path_factory.mktemp("plain")
    return {"v2": _tiny_ppo(d / "v2" / "model.zip"),
            "odd": _tiny_ppo(d / "odd" / "model.zip", observation_extras=["com_sole"])}


def _rewrite(src: Path, dst: Path, member: str, data: bytes) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(src) as zi, zipfile.ZipFile(dst, "w") as zo:
        for item in zi.infolist():
            zo.writestr(item, data if item.filename == member else zi.read(item.filename))
    return dst


# ------------------------------------------------------------------ 1. disk full
def _stub(controller, sc, **_):
    """An episode without physics."""
    return {"fallen": sc.index % 2 == 1, "time_of_fall": 1.0 if sc.index % 2 else None, "sim_unstable": False,
            "max_com_error": 0.01 + sc.index / 3, "min_zmp_margin": 0.02, "peak_joint_torque": 1.5}


@pytest.fixture
def stub(monkeypatch):
    monkeypatch.setattr(cli, "run_episode", _stub)


STUB_ARGS = ["--suite", STUB_SUITE, "--controllers", "open_loop", "--workers", "1", "--episodes", "4"]


def _fsync_full(monkeypatch, when):
    """``os.fsync`` fails with ENOSPC for the descriptors ``when(fd)`` picks."""
    real = os.fsync

    def fsync(fd):
        if when(fd):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(fd)

    monkeypatch.setattr(os, "fsync", fsync)


def test_disk_full_writing_a_record_is_one_clear_error_and_nothing_half_written_counts(capsys, tmp_path, stub,
                                                                                        monkeypatch):
    """Before: a raw OSError traceback out of main()."""
    out = tmp_path / "o"
    ep = out / STUB_SUITE / "episodes.jsonl"
    n = {"records": 0}

    def second_record(fd):
        if not ep.exists() or not os.path.samestat(os.fstat(fd), os.stat(ep)):
            return False
        n["records"] += 1
        return n["records"] >= 2

    _fsync_full(monkeypatch, second_record)
    rc, err = _main(capsys, *STUB_ARGS, "--out", str(out))
    assert rc == 2, err
    assert f"cannot write {ep} (the episode records): the disk is full (No space left on device)" in err
    assert "Traceback" not in err and err.count("No space left") == 1 and "--resume" in err
    # the line whose fsync failed is cut off again: one whole record, nothing torn, no lock, no temporary file
    assert ep.read_bytes().count(b"\n") == 1 and ep.read_bytes().endswith(b"\n")
    scenarios = make_suite(STUB_SUITE, 4, 0)
    recs, _ = read_records(ep, scenarios, scenario_hash(scenarios))
    assert [r["index"] for r in recs] == [0]
    assert _files(out) == [f"{STUB_SUITE}/episodes.jsonl", f"{STUB_SUITE}/manifest.json"]
    # space again: --resume completes it, each episode once
    monkeypatch.undo()
    monkeypatch.setattr(cli, "run_episode", _stub)
    rc, err = _main(capsys, *STUB_ARGS, "--out", str(out), "--resume")
    assert rc == 0, err
    assert [r["index"] for r in read_records(ep, scenarios, scenario_hash(scenarios))[0]] == [0, 1, 2, 3]


def test_disk_full_writing_the_manifest_leaves_nothing(capsys, tmp_path, stub, monkeypatch):
    out = tmp_path / "o"
    _fsync_full(monkeypatch, lambda fd: True)
    rc, err = _main(capsys, *STUB_ARGS, "--out", str(out))
    assert rc == 2, err
    assert f"cannot write {out / STUB_SUITE / 'manifest.json'}: the disk is full" in err and "Traceback" not in err
    assert _files(out) == []  # no manifest, no temporary file, no lock; the folders made for the lock removed


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_atomic_write_on_a_full_disk_fails_once_and_keeps_the_old_file(tmp_path, monkeypatch):
    """A buffered write on a full disk fails at the flush; before, closing the file flushed
    again: a second OSError "during handling of the above exception"."""
    target = tmp_path / "summary.json"
    target.write_text("old")
    real = fileio.tempfile.mkstemp

    def mkstemp(**kw):  # the temporary file's writes go to /dev/full (ENOSPC), like a full disk's
        fd, name = real(**kw)
        os.close(fd)
        return os.open("/dev/full", os.O_WRONLY), name

    monkeypatch.setattr(fileio.tempfile, "mkstemp", mkstemp)
    with pytest.raises(BalanceEnvWriteError) as info:
        atomic_write(target, "x" * 100_000)
    assert str(info.value) == (f"cannot write {target}: the disk is full (No space left on device): free some "
                               "space and run it again")
    assert info.value.path == target and info.value.errno == errno.ENOSPC and isinstance(info.value, OSError)
    assert sum(isinstance(e, OSError) and not isinstance(e, BalanceEnvWriteError) for e in _chain(info.value)) == 1
    assert target.read_text() == "old" and _files(tmp_path) == ["summary.json"]
    with pytest.raises(BalanceEnvWriteError), atomic_file(target, "wb") as f:
        f.write(b"y")
        raise OSError(errno.EDQUOT, os.strerror(errno.EDQUOT))
    assert target.read_text() == "old" and _files(tmp_path) == ["summary.json"]


def test_disk_full_writing_a_checkpoint_is_one_clear_error(tmp_path, capsys, monkeypatch):
    """Before: the checkpoint's OSError, then result.yml's on top of it, as a traceback."""
    out = tmp_path / "run"
    full = {"yes": False}
    real_save = BaseAlgorithm.save

    def save(self, path, *args, **kwargs):
        if "checkpoints" in str(path):
            full["yes"] = True
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real_save(self, path, *args, **kwargs)

    monkeypatch.setattr(BaseAlgorithm, "save", save)
    _fsync_full(monkeypatch, lambda fd: full["yes"])  # from then on every write fails (result.yml too)
    with pytest.raises(SystemExit) as exc:
        train.main(["--algo", "ppo", "--action-mode", "residual", "--env-kwargs", '{"episode_duration": 0.5}',
                    "--timesteps", "256", "--hyperparams", "n_steps=128", "batch_size=64", "n_epochs=1",
                    "--eval-freq", "0", "--checkpoint-freq", "128", "--verbose", "0", "--no-progress",
                    "--out", str(out)])
    err = capsys.readouterr().err
    assert exc.value.code == 2, err
    ckpt = out / "checkpoints" / "rl_model_128_steps.zip"
    assert err.strip().splitlines() == [f"{train.build_parser().prog}: error: cannot write {ckpt}: the disk is "
                                        "full (No space left on device): free some space and run it again"]
    # nothing of the failed checkpoint is left for --resume to find (its statistics were written first)
    assert _files(out / "checkpoints") == [] and not list(out.rglob("*.tmp")) and not (out / "result.yml").exists()


# ------------------------------------------------------------------ 2. a string in a record field
@pytest.fixture
def folder(tmp_path):
    scenarios = make_suite(STUB_SUITE, 2, 0)
    h = scenario_hash(scenarios)
    f = ResultsFolder(tmp_path / "f", make_manifest(STUB_SUITE, 0, 2, scenarios, h), scenarios)
    f.open(resume=False)
    with f.append() as out:
        for sc in scenarios:
            f.write_record(out, {"scenario_hash": h, "suite": STUB_SUITE, "controller": "open_loop",
                                 "index": sc.index, "level": sc.level, "pattern": sc.pattern,
                                 "pushes": list(sc.pushes), **_stub("open_loop", sc)})
    return f


def _edit_line(folder, n: int, field: str, value, redigest: bool) -> None:
    lines = folder.episodes_path.read_text().splitlines(keepends=True)
    rec = json.loads(lines[n - 1])
    rec[field] = value
    if redigest:  # a foreign writer: a record with a valid digest
        rec[DIGEST_KEY] = record_digest(rec, folder.manifest["scenario_hash"])
    lines[n - 1] = json.dumps(rec) + "\n"
    folder.episodes_path.write_text("".join(lines))


@pytest.mark.parametrize("redigest", [False, True], ids=["by-hand", "foreign-writer"])
@pytest.mark.parametrize("field, value, message", [
    ("fallen", "no", "field 'fallen' must be true or false, got 'no' (a string)"),
    ("max_com_error", "0.01", "field 'max_com_error' must be a number, got '0.01' (a string)"),
    ("time_of_fall", "n/a", "field 'time_of_fall' must be a number or null, got 'n/a' (a string)"),
    ("peak_joint_torque", True, "field 'peak_joint_torque' must be a number, got True (a boolean)"),
    ("sim_unstable", 0, "field 'sim_unstable' must be true or false, got 0 (a number)"),
    ("index", "1", "field 'index' must be an integer, got '1' (a string)"),
])
def test_a_wrong_type_in_a_record_field_is_named(folder, field, value, message, redigest):
    """Before: by hand, "does not match its digest" (the field not named) or, for 'fallen',
    all three of controller/index/fallen; with a valid digest, the record was counted and
    summarize failed later with a TypeError."""
    _edit_line(folder, 2, field, value, redigest)
    with pytest.raises(BalanceEnvValueError) as info:
        read_records(folder.episodes_path, folder.scenarios, folder.manifest["scenario_hash"])
    assert f"{folder.episodes_path}, line 2: {message}" in str(info.value)


def test_resume_names_the_file_line_and_field(capsys, tmp_path, stub):
    out = tmp_path / "o"
    assert _main(capsys, *STUB_ARGS, "--out", str(out))[0] == 0
    ep = out / STUB_SUITE / "episodes.jsonl"
    lines = ep.read_text().splitlines(keepends=True)
    rec = json.loads(lines[2])
    rec["max_com_error"] = "high"
    rec[DIGEST_KEY] = record_digest(rec, rec["scenario_hash"])
    lines[2] = json.dumps(rec) + "\n"
    ep.write_text("".join(lines))
    before = {p: (out / p).read_bytes() for p in _files(out)}
    rc, err = _main(capsys, *STUB_ARGS, "--out", str(out), "--resume")
    assert rc == 2 and f"{ep}, line 3: field 'max_com_error' must be a number, got 'high'" in err, err
    assert "Traceback" not in err and {p: (out / p).read_bytes() for p in _files(out)} == before


# ------------------------------------------------------------------ 3. agents checked before anything is written
def test_a_sac_name_for_a_ppo_model_fails_before_anything_is_written(capsys, tmp_path, toy, models):
    """Before: the manifest and open_loop's episodes were written first."""
    bundled = tmp_path / "bundled"
    shutil.copytree(BUNDLED, bundled)
    for model, extra in ((models["v2"], ["--agent-action-mode", "residual"]), (bundled / "model.zip", [])):
        out = tmp_path / "o"
        rc, err = _main(capsys, "--suite", toy, "--workers", "1", "--controllers", f"open_loop,sac:{model}", *extra,
                        "--out", str(out))
        assert rc == 2 and not out.exists(), err  # no manifest, no episode
        assert f"{model} is a PPO model" in err and f"use ppo:{model}" in err and "Traceback" not in err, err


@pytest.mark.parametrize("damage, message", [
    ("policy.pth", r"policy\.pth is not a PyTorch file .*the model file is damaged"),
    ("data", r"the weights in policy\.pth do not fit the policy rebuilt"),
])
def test_a_damaged_model_fails_before_anything_is_written(capsys, tmp_path, toy, models, damage, message):
    src = models["v2"]
    if damage == "policy.pth":
        bad = _rewrite(src, tmp_path / "bad" / "model.zip", "policy.pth", b"not a torch file " * 8)
    else:  # a readable zip whose data names another network than its weights
        with zipfile.ZipFile(src) as z:
            data = json.loads(z.read("data"))
        data["policy_kwargs"] = {**data["policy_kwargs"], "net_arch": [16]}
        bad = _rewrite(src, tmp_path / "bad" / "model.zip", "data", json.dumps(data).encode())
    out = tmp_path / "o"
    rc, err = _main(capsys, "--suite", toy, "--workers", "2", "--controllers", f"open_loop,ppo:{bad}",
                    "--agent-action-mode", "residual", "--out", str(out))
    assert rc == 2 and not out.exists(), err  # no manifest, no episode
    assert re.search(message, err) and str(bad) in err and "Traceback" not in err, err


# ------------------------------------------------------------------ 4. a plain -v2 model, 5. its warnings once
@pytest.mark.parametrize("workers", [1, 2])
def test_a_plain_v2_model_is_scored_in_its_layout_and_warns_once(capsys, tmp_path, toy, models, workers):
    """Before: run with the 69-value observation: "Unexpected observation shape (69,) ...,
    please use (82,)", after open_loop's episodes, and the loader's warning (no
    VecNormalize statistics) once per episode."""
    out = tmp_path / "o"
    spec = f"ppo:{models['v2']}"
    with warnings.catch_warnings(record=True) as leaked:
        warnings.simplefilter("always")
        rc, err = _main(capsys, "--suite", toy, "--workers", str(workers), "--controllers", f"open_loop,{spec}",
                        "--agent-action-mode", "residual", "--out", str(out))
    assert rc == 0, err
    assert (f"{spec}: the model records no env (no config.yml): its 82 observations are the layout of "
            f"{STAND}, {balance_env.WALK_ID} (observation_extras='all')") in err
    assert err.count("no VecNormalize statistics found") == 1, err
    assert f"warning: {spec}: {models['v2']}: no VecNormalize statistics found" in err
    assert not [w for w in leaked if "VecNormalize" in str(w.message)]  # printed by the run, not left to Python
    recs = [json.loads(line) for line in (out / toy / "episodes.jsonl").read_text().splitlines()]
    assert sorted(r["index"] for r in recs if r["controller"] == spec) == [0, 1, 2]
    if workers == 1:  # the same episode as with the layout given by hand
        sc = make_suite(toy, 2, 0)[1]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            by_hand = run_episode(spec, sc, action_mode="residual", env_kwargs={"observation_extras": "all"})
        (rec,) = [r for r in recs if r["controller"] == spec and r["index"] == 1]
        assert {k: rec[k] for k in by_hand} == json.loads(json.dumps(by_hand))


def test_an_unknown_layout_is_an_early_error_listing_the_known_sizes(capsys, tmp_path, toy, models):
    out = tmp_path / "o"
    spec = f"ppo:{models['odd']}"
    rc, err = _main(capsys, "--suite", toy, "--workers", "1", "--controllers", f"open_loop,{spec}",
                    "--agent-action-mode", "residual", "--out", str(out))
    assert rc == 2 and "Traceback" not in err, err
    assert f"controller {spec!r} takes observations of 72 numbers, but its env" in err and "gives 69" in err
    assert (f"the known observation layouts, with action mode 'residual', give 82 ({STAND}, {balance_env.WALK_ID}"
            ": observation_extras='all'); 69 (") in err
    assert "--agent-env-id" in err and "--agent-env-kwargs" in err
    assert not out.exists()


def test_agent_env_id_names_the_layout(capsys, tmp_path, toy, models):
    spec = f"ppo:{models['v2']}"
    out = tmp_path / "o"
    rc, err = _main(capsys, "--suite", toy, "--controllers", spec, "--agent-action-mode", "residual",
                    "--agent-env-id", balance_env.STAND_ID_V1, "--out", str(out))
    assert rc == 2 and f"takes observations of 82 numbers, but --agent-env-id {balance_env.STAND_ID_V1!r}" in err
    assert "gives 69" in err and not out.exists()
    rc, err = _main(capsys, "--suite", toy, "--controllers", spec, "--agent-action-mode", "residual",
                    "--agent-env-id", "balance_env/HOAP1Stand-v9", "--out", str(out))
    assert rc == 2 and "--agent-env-id 'balance_env/HOAP1Stand-v9' is not a registered id" in err
    assert "did you mean" in err and not out.exists()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs, _ = cli.check_agents({toy: [spec]}, cli._agent_options("residual", None, STAND))
    assert runs == {spec: {"action_mode": "residual", "env_kwargs": {"observation_extras": "all"}}}


# ------------------------------------------------------------------ 5. warnings while running, once per agent
class _Warns:
    """A policy that warns when loaded and at every step (in the residual mode: zeros)."""

    env_id = None
    action_mode = "residual"
    env_kwargs: dict = {}

    def predict(self, obs):
        warnings.warn("acting on a guess", UserWarning, stacklevel=1)
        warnings.warn("step size is approximate", RuntimeWarning, stacklevel=1)
        return np.zeros(3, np.float32)


class _WarnsLoader:
    def check(self, name, action_mode=None):
        pass

    def fingerprint(self, name):
        return "warns"

    def load(self, name, action_mode=None, env_kwargs=None):
        warnings.warn(f"{name}: the env kwargs are ignored", UserWarning, stacklevel=1)
        return _Warns()

    def bundled(self, suite=None):
        return []


@pytest.fixture
def warns_loader():
    register_policy_loader("warns", _WarnsLoader())
    try:
        yield "warns:x"
    finally:
        unregister_policy_loader("warns")


@pytest.mark.parametrize("workers", [1, 2])
def test_agent_warnings_are_printed_once_per_agent(capsys, tmp_path, toy, warns_loader, workers):
    """Before: once per episode (a load per episode, every step's), in each worker."""
    with warnings.catch_warnings(record=True) as leaked:
        warnings.simplefilter("always")
        rc, err = _main(capsys, "--suite", toy, "--workers", str(workers), "--controllers", warns_loader,
                        "--episodes", "3", "--out", str(tmp_path / "o"))
    assert rc == 0, err
    assert err.count(f"warning: {warns_loader}: {warns_loader}: the env kwargs are ignored") == 1, err
    assert err.count(f"warning: {warns_loader}: acting on a guess") == 1, err
    assert err.count(f"warning: {warns_loader}: RuntimeWarning: step size is approximate") == 1, err
    assert not [w for w in leaked if "guess" in str(w.message) or "ignored" in str(w.message)]
