"""Issue 20, item 8 (the evaluate side): locked result folders, record digests, and
atomic writes that respect the umask.

The lock and digest tests that need no physics run ``evaluate`` in-process with a stub
episode (``cli.run_episode`` replaced: the same code path but the simulation); the ones
about real processes start ``evaluate.py`` with one short standing episode."""

import json
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from balance_env.benchmark import cli, make_suite, scenario_hash
from balance_env.benchmark.store import DIGEST_KEY, ResultsFolder, make_manifest, read_records, record_digest
from balance_env.errors import BalanceEnvError, BalanceEnvLockedError, BalanceEnvValueError
from balance_env.fileio import LOCK_NAME, atomic_file, atomic_write, file_mode, folder_lock

ROOT = Path(__file__).resolve().parents[1]
SUITE = "stand-model-error"
TINY = ["--suite", SUITE, "--controllers", "open_loop", "--no-plots", "--quiet", "--workers", "1"]


def _tree(root: Path) -> dict[str, bytes | None]:
    """Every path under ``root`` with its bytes (None: a folder)."""
    return {p.relative_to(root).as_posix(): (None if p.is_dir() else p.read_bytes())
            for p in sorted(root.rglob("*"))}


def _stub(controller, sc, **_):
    """An episode without physics: falls on odd scenario indices."""
    return {"fallen": sc.index % 2 == 1, "time_of_fall": 1.0 if sc.index % 2 else None, "sim_unstable": False,
            "max_com_error": 0.01 + sc.index / 3, "min_zmp_margin": 0.02, "peak_joint_torque": 1.5}


@pytest.fixture
def stub(monkeypatch):
    monkeypatch.setattr(cli, "run_episode", _stub)


def _main(capsys, *args):
    rc = cli.main([*TINY, *args])
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


# --- folder_lock ----------------------------------------------------------------------------------

def test_folder_lock_refuses_a_second_writer_naming_the_holder(tmp_path):
    d = tmp_path / "a" / "b"
    with folder_lock(d, "results") as held:
        assert held == d and d.is_dir()
        assert (d / LOCK_NAME).read_text().split()[0] == str(os.getpid())
        with pytest.raises(BalanceEnvLockedError) as exc:  # another open file, even in this process
            with folder_lock(d, "results", hint="or use another --out"):
                pass
        assert exc.value.pid == os.getpid() and exc.value.path == d
        msg = str(exc.value)
        assert f"pid {os.getpid()}" in msg and str(d) in msg and "or use another --out" in msg
        assert isinstance(exc.value, BalanceEnvError) and (d / LOCK_NAME).exists()  # the holder's file stays
    assert not (tmp_path / "a").exists()  # the lock file and the folders it made (still empty) are gone
    with folder_lock(d):  # and it can be taken again
        (d / "x").write_text("kept")
    assert sorted(p.name for p in d.iterdir()) == ["x"]  # a folder with contents stays, the lock file goes


@pytest.mark.parametrize("error", [KeyboardInterrupt, RuntimeError])
def test_folder_lock_is_released_on_ctrl_c_and_on_exceptions(tmp_path, error):
    with pytest.raises(error):
        with folder_lock(tmp_path / "d"):
            raise error()
    with folder_lock(tmp_path / "d"):
        pass


def test_a_lock_left_by_a_killed_process_does_not_block(tmp_path):
    d = tmp_path / "d"
    code = ("import sys, time\nfrom balance_env.fileio import folder_lock\n"
            "with folder_lock(sys.argv[1], 'results'):\n    print('locked', flush=True)\n    time.sleep(600)\n")
    proc = subprocess.Popen([sys.executable, "-c", code, str(d)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(BalanceEnvLockedError, match=f"pid {proc.pid}"):
            with folder_lock(d):
                pass
    finally:
        proc.kill()
        proc.wait()
    assert (d / LOCK_NAME).read_text().split()[0] == str(proc.pid)  # left behind by the kill
    with folder_lock(d):
        assert (d / LOCK_NAME).read_text().split()[0] == str(os.getpid())


def _child_holds_no_copy(fd: int, lock: str) -> None:
    try:
        st = os.fstat(fd)
    except OSError:
        os._exit(0)
    os._exit(1 if os.path.samestat(st, os.stat(lock)) else 0)  # (the number may be reused for another file)


@pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="no fork on this platform")
def test_a_forked_worker_does_not_keep_the_lock(tmp_path):
    """Pool workers are forked while the folders are locked: they close their copies, so
    a worker outliving its parent cannot keep the folder locked."""
    from balance_env import fileio

    with folder_lock(tmp_path / "d"):
        (fd,) = fileio._held
        p = mp.get_context("fork").Process(target=_child_holds_no_copy,
                                                args=(fd, str(tmp_path / "d" / LOCK_NAME)))
        p.start()
        p.join(30)
        assert p.exitcode == 0
        assert (tmp_path / "d" / LOCK_NAME).exists()  # the parent still holds it
        with pytest.raises(BalanceEnvLockedError):
            with folder_lock(tmp_path / "d"):
                pass
    assert not fileio._held


def test_a_path_that_is_a_file_cannot_be_locked(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(BalanceEnvError, match="is not a folder"):
        with folder_lock(tmp_path / "f" / "sub"):
            pass


# --- umask ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("umask, mode", [(0o077, 0o600), (0o022, 0o644), (0o002, 0o664)])
def test_atomic_writes_respect_the_umask(tmp_path, monkeypatch, umask, mode):
    from balance_env import fileio

    old = os.umask(umask)
    try:
        assert file_mode() == mode
        atomic_write(tmp_path / "a.txt", "x")
        with atomic_file(tmp_path / "b.bin") as f:
            f.write(b"y")
        with folder_lock(tmp_path / "d"):
            lock_mode = (tmp_path / "d" / LOCK_NAME).stat().st_mode & 0o777
        with open(tmp_path / "plain", "w") as f:  # what an ordinary write gives
            f.write("z")
        # where /proc/self/status cannot be read: the umask is read by setting and restoring it
        monkeypatch.setattr(fileio, "open", lambda *a, **k: (_ for _ in ()).throw(OSError("no /proc")),
                            raising=False)
        assert file_mode() == mode and os.umask(umask) == umask  # unchanged
    finally:
        os.umask(old)
    for name in ("a.txt", "b.bin"):
        assert (tmp_path / name).stat().st_mode & 0o777 == mode == (tmp_path / "plain").stat().st_mode & 0o777
    assert lock_mode == mode
    assert (tmp_path / "a.txt").read_text() == "x" and (tmp_path / "b.bin").read_bytes() == b"y"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.bin", "plain"]  # no temporary left


def test_an_evaluate_run_under_umask_077_writes_private_files(capsys, tmp_path, stub):
    old = os.umask(0o077)
    try:
        rc, _, err = _main(capsys, "--episodes", "2", "--out", str(tmp_path / "o"))
    finally:
        os.umask(old)
    assert rc == 0, err
    files = [p for p in (tmp_path / "o").rglob("*") if p.is_file()]
    assert sorted(p.name for p in files) == ["episodes.jsonl", "manifest.json", "summary.json", "summary.md"]
    assert {p.stat().st_mode & 0o777 for p in files} == {0o600}


# --- evaluate holds its folders' locks ------------------------------------------------------------

def test_evaluate_refuses_a_locked_folder_and_writes_nothing(capsys, tmp_path, stub):
    out = tmp_path / "o"
    with folder_lock(out / SUITE, "results"):
        before = _tree(tmp_path)
        for extra in ((), ("--resume",)):
            rc, _, err = _main(capsys, "--episodes", "2", "--out", str(out), *extra)
            assert rc == 2 and f"pid {os.getpid()}" in err and str(out / SUITE) in err and "Traceback" not in err
            assert _tree(tmp_path) == before
    assert not out.exists()
    rc, _, err = _main(capsys, "--episodes", "2", "--out", str(out))
    assert rc == 0, err
    assert not (out / SUITE / LOCK_NAME).exists()


def test_several_suites_lock_out_for_the_comparison(capsys, tmp_path, stub):
    out = tmp_path / "o"
    args = ["--suite", f"{SUITE},stand-model-error-oracle", "--episodes", "1", "--out", str(out)]
    with folder_lock(out, "results"):
        rc, _, err = _main(capsys, *args)
        assert rc == 2 and f"pid {os.getpid()}" in err and str(out) in err
        assert sorted(p.name for p in out.iterdir()) == [LOCK_NAME]
    # the second suite's folder locked: the first one (locked and checked already) is left as it was
    with folder_lock(out / "stand-model-error-oracle", "results"):
        rc, _, err = _main(capsys, *args)
        assert rc == 2 and "stand-model-error-oracle" in err
        assert sorted(p.name for p in out.iterdir()) == ["stand-model-error-oracle"]
    rc, _, err = _main(capsys, *args)
    assert rc == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["comparison.md", SUITE, "stand-model-error-oracle"]


def test_a_locked_draw_folder_stops_every_draw(capsys, tmp_path, stub):
    out = tmp_path / "o"
    args = ["--suite-seeds", "0,1", "--episodes", "1", "--out", str(out)]
    with folder_lock(cli.draw_folder(out, SUITE, 1), "results"):
        rc, _, err = _main(capsys, *args)
        assert rc == 2 and f"pid {os.getpid()}" in err and "seed-1" in err
        assert sorted(p.name for p in (out / SUITE).iterdir()) == ["seed-1"]  # seed-0 not started
        assert sorted(p.name for p in (out / SUITE / "seed-1").iterdir()) == [LOCK_NAME]
    with folder_lock(out / SUITE, "results"):  # the suite's folder (pooled.json) is locked too
        rc, _, err = _main(capsys, *args)
        assert rc == 2 and f"pid {os.getpid()}" in err
    assert _main(capsys, *args)[0] == 0
    assert sorted(p.name for p in (out / SUITE).iterdir()) == ["pooled.json", "pooled.md", "seed-0", "seed-1"]
    assert not list(out.rglob(LOCK_NAME))


def test_the_lock_is_released_on_ctrl_c_and_the_run_resumes(capsys, tmp_path, monkeypatch):
    calls = []

    def interrupted(controller, sc, **kw):
        calls.append(sc.index)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return _stub(controller, sc)

    monkeypatch.setattr(cli, "run_episode", interrupted)
    out = tmp_path / "o"
    rc, _, err = _main(capsys, "--episodes", "3", "--out", str(out))
    assert rc == 130 and "--resume" in err
    assert not (out / SUITE / LOCK_NAME).exists()
    assert (out / SUITE / "episodes.jsonl").read_text().count("\n") == 1
    monkeypatch.setattr(cli, "run_episode", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("boom")))
    with pytest.raises(RuntimeError, match="boom"):  # an unexpected exception releases it too
        cli.main([*TINY, "--episodes", "3", "--out", str(out), "--resume"])
    assert not (out / SUITE / LOCK_NAME).exists()
    monkeypatch.setattr(cli, "run_episode", _stub)
    rc, _, err = _main(capsys, "--episodes", "3", "--out", str(out), "--resume")
    assert rc == 0, err
    recs, _ = read_records(out / SUITE / "episodes.jsonl", make_suite(SUITE, 3, 0),
                           scenario_hash(make_suite(SUITE, 3, 0)))
    assert sorted(r["index"] for r in recs) == [0, 1, 2]


def _evaluate(out: Path, *extra: str) -> list[str]:
    return [sys.executable, str(ROOT / "evaluate.py"), *TINY, "--episodes", "3", "--out", str(out), *extra]


def _keys(ep: Path) -> list[tuple[str, int]]:
    return sorted((r["controller"], r["index"]) for r in map(json.loads, ep.read_text().splitlines()))


def test_a_second_evaluate_process_is_refused_while_the_first_runs(tmp_path):
    """Two real processes on one --out: the second, started while the first holds the
    folder, exits 2 naming the first one's pid and writes nothing; the first finishes."""
    out = tmp_path / "o"
    lock = out / SUITE / LOCK_NAME
    first = subprocess.Popen(_evaluate(out), cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and first.poll() is None:
            try:
                if lock.read_text().split()[:1] == [str(first.pid)]:
                    break
            except (OSError, IndexError):
                pass
            time.sleep(0.01)
        first.send_signal(signal.SIGSTOP)  # it keeps the lock while stopped: no race with its end
        assert lock.exists() and lock.read_text().split()[:1] == [str(first.pid)], \
            "the first run ended before it could be stopped"
        before = _tree(tmp_path)
        for extra in ((), ("--resume",)):
            second = subprocess.run(_evaluate(out, *extra), cwd=ROOT, capture_output=True, text=True, timeout=300)
            assert second.returncode == 2, second.stderr
            assert f"pid {first.pid}" in second.stderr and "Traceback" not in second.stderr
            assert _tree(tmp_path) == before  # the second wrote nothing
    finally:
        first.send_signal(signal.SIGCONT)
    _, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    ep = out / SUITE / "episodes.jsonl"
    assert _keys(ep) == [("open_loop", i) for i in range(3)]
    assert not lock.exists()


def test_two_concurrent_resumes_never_duplicate_records(tmp_path):
    """Started together (before the lock, both exited 0 with every record twice): one runs,
    the other is refused or, if it comes after, finds nothing left to run."""
    out = tmp_path / "o"
    procs = [subprocess.Popen(_evaluate(out, "--resume"), cwd=ROOT, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [(p.communicate(timeout=300)[1], p.returncode)[::-1] for p in procs]
    assert sorted(rc for rc, _ in results)[0] == 0, results
    for rc, err in results:
        assert rc == 0 or (rc == 2 and "is locked by another process (pid" in err), err
    ep = out / SUITE / "episodes.jsonl"
    assert _keys(ep) == [("open_loop", i) for i in range(3)]  # each once
    assert not list(out.rglob(LOCK_NAME))


# --- digests --------------------------------------------------------------------------------------

def test_record_digest_is_canonical_and_covers_the_record_and_the_scenario_list():
    rec = {"b": 1, "a": [1.5, None, True], "digest": "ignored"}
    d = record_digest(rec, "h1")
    assert len(d) == 16 and all(c in "0123456789abcdef" for c in d)
    assert d == record_digest({"a": [1.5, None, True], "b": 1}, "h1")  # key order and the digest field: no matter
    assert d != record_digest(rec, "h2")
    assert d != record_digest({**rec, "b": 2}, "h1") != record_digest({**rec, "a": [1.5, None, False]}, "h1")


def _run_stub(capsys, out: Path, *extra: str) -> Path:
    rc, _, err = _main(capsys, "--episodes", "4", "--out", str(out), *extra)
    assert rc == 0, err
    return out / SUITE / "episodes.jsonl"


def test_every_record_carries_its_digest_and_nothing_else_sees_it(capsys, tmp_path, stub):
    ep = _run_stub(capsys, tmp_path / "o")
    scenarios = make_suite(SUITE, 4, 0)
    h = scenario_hash(scenarios)
    lines = ep.read_text().splitlines()
    for line in lines:
        rec = json.loads(line)
        assert list(rec)[-1] == DIGEST_KEY and rec[DIGEST_KEY] == record_digest(rec, h)
    recs, _ = read_records(ep, scenarios, h)
    assert len(recs) == 4 and not any(DIGEST_KEY in r for r in recs)
    for name in ("summary.json", "summary.md"):
        assert DIGEST_KEY not in (ep.parent / name).read_text()
    # the same inputs, the same bytes
    assert _run_stub(capsys, tmp_path / "again").read_bytes() == ep.read_bytes()


def test_a_real_run_gives_byte_identical_episode_files(capsys, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for out in (a, b):
        rc, _, err = _main(capsys, "--episodes", "1", "--out", str(out))
        assert rc == 0, err
    ep = a / SUITE / "episodes.jsonl"
    assert ep.read_bytes() == (b / SUITE / "episodes.jsonl").read_bytes()
    scenarios = make_suite(SUITE, 1, 0)
    (rec,) = read_records(ep, scenarios, scenario_hash(scenarios))[0]
    assert DIGEST_KEY not in rec and isinstance(rec["max_com_error"], float)


def _edit_fallen(rec):
    return {**rec, "fallen": not rec["fallen"]}


def _shorten_a_number(rec):
    return {**rec, "max_com_error": round(rec["max_com_error"], 3)}


def _other_controller(rec):
    return {**rec, "controller": "cog_jacobian"}


def _no_digest(rec):
    return {k: v for k, v in rec.items() if k != DIGEST_KEY}


def _bad_digest(rec):
    return {**rec, DIGEST_KEY: 42}


@pytest.mark.parametrize("edit, message", [
    (_edit_fallen, "does not match its digest"),
    (_shorten_a_number, "does not match its digest"),
    (_other_controller, "does not match its digest"),
    (_bad_digest, "does not match its digest"),
    (_no_digest, "has no 'digest'"),
])
def test_resume_refuses_a_changed_record(capsys, tmp_path, stub, edit, message):
    ep = _run_stub(capsys, tmp_path / "o")
    lines = ep.read_text().splitlines(keepends=True)
    rec = json.loads(lines[1])
    assert rec["fallen"] is True  # the stub's scenario 1: fell
    lines[1] = json.dumps(edit(rec)) + "\n"
    ep.write_text("".join(lines))
    before = _tree(tmp_path)
    rc, _, err = _main(capsys, "--episodes", "4", "--out", str(tmp_path / "o"), "--resume")
    assert rc == 2 and f"{ep}, line 2" in err and message in err and "Traceback" not in err, err
    assert _tree(tmp_path) == before


def test_a_torn_last_line_is_still_discarded_and_rerun(capsys, tmp_path, stub):
    ep = _run_stub(capsys, tmp_path / "o")
    whole = ep.read_bytes()
    ep.write_bytes(whole[:-30])  # a kill mid-write: the last line without its digest's end and newline
    _run_stub(capsys, tmp_path / "o", "--resume")
    assert ep.read_bytes() == whole


def test_read_records_names_the_file_and_line_of_a_bad_digest(tmp_path):
    scenarios = make_suite(SUITE, 2, 0)
    h = scenario_hash(scenarios)
    folder = ResultsFolder(tmp_path / "f", make_manifest(SUITE, 0, 2, scenarios, h), scenarios)
    folder.open(resume=False)
    with folder.append() as f:
        for sc in scenarios:
            rec = {"scenario_hash": h, "suite": SUITE, "controller": "open_loop", "index": sc.index,
                   "level": sc.level, "pattern": sc.pattern, "pushes": list(sc.pushes), **_stub("open_loop", sc)}
            folder.write_record(f, rec)
            assert DIGEST_KEY not in rec  # the caller's record is left alone
    recs, _ = read_records(folder.episodes_path, scenarios, h)
    assert [r["index"] for r in recs] == [0, 1]
    text = folder.episodes_path.read_text().replace('"fallen": true', '"fallen": false')
    folder.episodes_path.write_text(text)
    with pytest.raises(BalanceEnvValueError, match=r"episodes.jsonl, line 2: the record does not match its digest"):
        read_records(folder.episodes_path, scenarios, h)
