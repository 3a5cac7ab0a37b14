"""Issue 20 item 8, the training side: one writer per run folder, sweep seeds that die with
their sweep, and a resumed run that ends where the same run ends when it never stops.

Each test failed before: a second ``train.py`` on a folder another one was training into
was refused only for holding a run (no pid) and ``--force`` moved the live run's files
aside; a ``kill -9`` of a ``--workers 2`` sweep left both seeds training (ppid 1), and
``--resume`` of that sweep trained second copies into their folders; a run resumed from
a checkpoint between two rollouts ended elsewhere (PPO, rollouts of 256 steps, resumed
at 128: at 384 for a target of 384 and at 640 for 512, where the run that never stopped
ends at 512 for both).

Tiny runs (0.5 s episodes, rollouts of 128-256 steps), as in ``tests/test_train.py``.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from balance_env.agents import train  # noqa: E402
from balance_env.agents.runs import run_training  # noqa: E402

from balance_env.errors import BalanceEnvLockedError  # noqa: E402
from balance_env.fileio import LOCK_NAME, folder_lock  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHORT = json.dumps({"episode_duration": 0.5})
TINY = ["--algo", "ppo", "--action-mode", "residual", "--n-envs", "1", "--env-kwargs", SHORT,
        "--hyperparams", "n_steps=128", "batch_size=64", "n_epochs=1", "policy_kwargs={net_arch: [32, 32]}",
        "--eval-freq", "0", "--verbose", "0", "--no-progress"]
SUB_ENV = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
           "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _start(args: list[str]) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(ROOT / "train.py"), *args], cwd=ROOT, env=SUB_ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait(cond, proc: subprocess.Popen | None, timeout: float, what: str, poll: float = 0.2) -> None:
    deadline = time.time() + timeout
    while not cond():
        if proc is not None and proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the process ended before {what} (exit {proc.returncode}):\n{out}\n{err}")
        if time.time() > deadline:
            pytest.fail(f"no {what} within {timeout} s")
        time.sleep(poll)


def _holder(folder: Path) -> int | None:
    """The pid a folder's lock file names (None: no lock file)."""
    try:
        return int((folder / LOCK_NAME).read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def _alive(pid: int) -> bool:
    """Whether ``pid`` is a live process (a zombie, exited but not reaped, is not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rpartition(")")[2].split()[0] != "Z"
    except FileNotFoundError:
        return False
    except OSError:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True


def _children_of(pid: int) -> list[int]:
    """The live processes whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return sorted(out)


def _refused(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        train.main(argv)
    assert exc.value.code == 2
    return capsys.readouterr().err


def _steps(run: Path) -> int:
    with zipfile.ZipFile(run / "final_model.zip") as z:
        return json.loads(z.read("data"))["num_timesteps"]


# ---------------------------------------------------------------------------------- one writer per run folder
def test_a_second_writer_of_a_run_folder_is_refused_naming_the_pid(tmp_path, capsys):
    out = tmp_path / "run"
    proc = _start([*TINY, "--timesteps", "1000000", "--checkpoint-freq", "128", "--out", str(out)])
    try:
        _wait(lambda: (out / "checkpoints" / "rl_model_128_steps.zip").is_file(), proc, 240, "first checkpoint")
        config = (out / "config.yml").read_text()
        ckpt = out / "checkpoints" / "rl_model_128_steps.zip"
        for argv in ([*TINY, "--timesteps", "512", "--out", str(out)],                # a second run
                     [*TINY, "--timesteps", "512", "--out", str(out), "--force"],     # ... that would move it aside
                     ["--resume", str(ckpt), "--timesteps", "2048", "--verbose", "0"]):  # a resume of its checkpoint
            err = _refused(argv, capsys)
            assert f"locked by another process (pid {proc.pid})" in err and str(out) in err, err
        with pytest.raises(BalanceEnvLockedError) as exc:  # the function sweeps call
            run_training(train.read_config(out / "config.yml"), out)
        assert exc.value.pid == proc.pid
        assert _holder(out) == proc.pid  # the run holds its folder's lock, naming its pid
        assert (out / "config.yml").read_text() == config  # nothing written by the refused writers
        assert not list(tmp_path.glob("run.replaced-*"))  # --force moved nothing aside
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=120)
        assert proc.returncode == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    # the lock went with its holder: the folder resumes
    assert not (out / LOCK_NAME).exists()
    done = yaml.safe_load((out / "result.yml").read_text())["num_timesteps"]
    assert train.main(["--resume", str(out / "final_model.zip"), "--timesteps", str(done + 128), "--verbose", "0",
                       "--no-progress"]) == 0


# ---------------------------------------------------------------------------------- sweeps
def test_seeds_die_with_a_killed_sweep_and_a_resume_refuses_a_live_seed(tmp_path, capsys):
    sweep = tmp_path / "sw"
    runs = [sweep / "seed_0", sweep / "seed_1"]
    proc = _start([*TINY, "--timesteps", "1000000", "--checkpoint-freq", "0", "--seeds", "0,1", "--workers", "2",
                   "--out", str(sweep)])
    children: list[int] = []
    try:
        def training() -> bool:  # both seeds have logged a rollout: they are inside learn()
            return all(len(_lines(r / "progress.csv")) >= 2 for r in runs)

        _wait(training, proc, 300, "two seeds training")
        children = _children_of(proc.pid)
        assert len(children) == 2, children  # one process per seed
        holders = {"sweep": _holder(sweep), "seeds": sorted(_holder(r) or 0 for r in runs)}
        proc.kill()  # kill -9: the sweep gets no chance to stop its seeds
        proc.wait()
        deadline = time.time() + 30
        while any(_alive(pid) for pid in children) and time.time() < deadline:
            time.sleep(0.2)
        assert not [pid for pid in children if _alive(pid)], "seeds still running after their sweep was killed"
        # the sweep held its own folder (sweep.yml), each seed its run folder, naming their pids
        assert holders == {"sweep": proc.pid, "seeds": sorted(children)}, holders
    finally:
        for pid in children:  # only the seeds this test started
            if _alive(pid):
                os.kill(pid, signal.SIGKILL)
        if proc.poll() is None:
            proc.kill()
        proc.wait()
    output = "".join(proc.communicate())  # the seeds' output too (they shared the sweep's pipes)
    for run in runs:  # each seed got SIGTERM: it saved and stopped
        assert (run / "result.yml").is_file(), output
        result = yaml.safe_load((run / "result.yml").read_text())
        assert result["status"] == "interrupted" and result["num_timesteps"] > 0
        assert (run / "final_model.zip").is_file() and not (run / LOCK_NAME).exists()
    # a seed folder still written by a live process: the resume is refused before anything is written
    manifest = (sweep / "sweep.yml").read_text()
    with folder_lock(runs[1], "a stray seed"):
        err = _refused(["--resume", str(sweep), "--verbose", "0", "--no-progress"], capsys)
    assert f"locked by another process (pid {os.getpid()})" in err and str(runs[1]) in err, err
    assert (sweep / "sweep.yml").read_text() == manifest
    # ... and the sweep's own folder, while another process writes it
    with folder_lock(sweep, "another sweep"):
        err = _refused(["--resume", str(sweep), "--verbose", "0", "--no-progress"], capsys)
    assert f"pid {os.getpid()}" in err and str(sweep) in err, err
    assert (sweep / "sweep.yml").read_text() == manifest


def _lines(path: Path) -> list[str]:
    try:
        return path.read_text().splitlines()
    except OSError:
        return []


# ---------------------------------------------------------------------------------- resume: the same end
def test_a_resumed_run_ends_where_the_run_that_never_stopped_ends(tmp_path):
    """Rollouts of 2 x 128 = 256 steps; the run that never stops ends at 512 for a target
    of 384 (SB3 completes the rollout that crosses it) and for 512.  Resumed from the
    checkpoint at 128 (mid-rollout), it ends there too: before, at 384 and at 640."""
    ref = tmp_path / "ref"
    args = [*TINY, "--n-envs", "2", "--vec-env", "dummy", "--checkpoint-freq", "128"]
    assert train.main([*args, "--timesteps", "384", "--out", str(ref)]) == 0
    result = yaml.safe_load((ref / "result.yml").read_text())
    assert (result["num_timesteps"], _steps(ref)) == (512, 512)  # the reference (unchanged behaviour)
    for target in (384, 512):
        run = tmp_path / f"resumed_{target}"
        shutil.copytree(ref, run)
        later = [f"checkpoints/rl_model{v}_{n}_steps.{e}" for n in (256, 384, 512)
                 for v, e in (("", "zip"), ("_vecnormalize", "pkl"), ("_vecnormalize", "npz"))]
        for name in ("final_model.zip", "result.yml", *later):  # what only the reference wrote after 128
            (run / name).unlink()
        ckpt = run / "checkpoints" / "rl_model_128_steps.zip"
        assert train.main(["--resume", str(ckpt), "--timesteps", str(target), "--verbose", "0", "--no-progress"]) == 0
        result = yaml.safe_load((run / "result.yml").read_text())
        assert (result["status"], result["start_timesteps"]) == ("completed", 128)
        assert (result["num_timesteps"], _steps(run)) == (512, 512), (target, result)
        assert (run / "checkpoints" / "rl_model_512_steps.zip").is_file()
