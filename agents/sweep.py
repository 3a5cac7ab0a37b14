"""Seed sweeps: ``train.py ... --seeds 0,1,2`` trains one run per seed, each in its own run
folder ``SWEEP/seed_<s>/`` (an ordinary train.py run: ``config.yml``, checkpoints, models,
``result.yml``), and writes the sweep's manifest ``SWEEP/sweep.yml``: the command, the
backend, and for every seed its run folder, its own command line and its final status.

Backends (``--backend``):

* ``local`` (default): the seeds one after the other in this process (``--workers 1``),
  or ``--workers N`` at a time, each in a fresh ``python`` process.
* ``ray``: each seed a Ray task (one CPU each).  ``ray.init()`` joins the cluster named
  by ``--ray-address`` or ``RAY_ADDRESS``, else starts a local one (``--workers N``: with
  N CPUs).  Every path handed to a task is absolute; a remote cluster must see the same
  filesystem for the run folders.

A seed's run is the run of ``train.py <the same options> --seed s --out SWEEP/seed_<s>``:
the command line (its ``argv`` in the manifest) builds and checks the seed's config, as
that command would, before any seed starts (:func:`balance_env.agents.train.seed_task`);
the seed then trains through :func:`balance_env.agents.runs.run_training`, the function
that command calls, whatever the backend (a :class:`SeedTask` is plain data: JSON to a
child process, as it is to a Ray task).  So a seed of a sweep and the same seed trained
alone give the same policy, bit for bit.  This module does not import
:mod:`balance_env.agents.train` (the command line is built on it, not the other way).

Locks and processes: a sweep holds the lock of ``SWEEP/`` while it runs (its
``sweep.yml``) and each seed's run that of its folder (:mod:`balance_env.agents.runs`);
before writing anything a sweep checks that no live process holds a seed's folder (a
seed of a killed sweep still training), so two sweeps, or a sweep and a stray seed,
never write into the same folder.  With ``--workers N`` each seed's process dies with
the sweep (:func:`die_with_parent`: SIGTERM, it saves and stops), also when the sweep is
killed outright.

``train.py --resume SWEEP [--timesteps N]`` continues a sweep seed by seed: a seed whose
model has reached the total (its run's ``n_timesteps``, or ``--timesteps``) is skipped;
one that stopped part-way (Ctrl-C, a kill, an error) continues from the checkpoint with
the most steps (``final_model.zip`` or ``checkpoints/rl_model_<N>_steps.zip``: the step
counter, optimiser and normalisation go on from there, so no step is counted twice); one
that never saved a model starts again from its own command line (what it wrote is moved
aside, as ``--force`` does).
"""

from __future__ import annotations

import ctypes
import dataclasses
import datetime
import json
import os
import re
import shlex
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml

from balance_env.errors import BalanceEnvError
from balance_env.fileio import folder_lock

from .config import ConfigError, RunConfig
from .files import CONFIG_NAME, SWEEP_NAME, atomic_write_text, dump_yaml
from .runs import checkpoint_timesteps, probe_unlocked, run_training

__all__ = ["SWEEP_NAME", "BACKENDS", "SeedTask", "seed_folder", "strip_options", "plan_new", "plan_resume",
           "run_sweep", "is_sweep_folder", "run_seed", "child_main", "die_with_parent", "check_ray"]

BACKENDS = ("local", "ray")
#: Options of the sweep itself, never passed on to a seed's run (name -> takes a value).
SWEEP_OPTIONS = {"--seeds": True, "--seed": True, "--backend": True, "--workers": True, "--ray-address": True,
                 "--out": True, "--resume": True, "--force": False, "--config-only": False}
_CKPT = re.compile(r"^rl_model_(\d+)_steps\.zip$")


def seed_folder(sweep: Path, seed: int) -> Path:
    return Path(sweep) / f"seed_{seed}"


def is_sweep_folder(path: str | Path) -> bool:
    return (Path(path) / SWEEP_NAME).is_file()


def strip_options(argv: list[str], options: dict[str, bool]) -> list[str]:
    """``argv`` without the given options (``--opt value`` and ``--opt=value``)."""
    out, i = [], 0
    while i < len(argv):
        a = argv[i]
        name = a.split("=", 1)[0]
        if name in options:
            i += 1 if ("=" in a or not options[name]) else 2
            continue
        out.append(a)
        i += 1
    return out


def _now() -> str:
    return datetime.datetime.now().astimezone().isoformat(timespec="seconds")


def _read_yaml(path: Path):
    try:
        return yaml.safe_load(path.read_text()) if path.is_file() else None
    except (OSError, yaml.YAMLError):
        return None


# ---------------------------------------------------------------------------------- plans
def plan_new(argv: list[str], seeds: list[int], sweep: Path, force: bool) -> list[dict]:
    """One entry per seed: its run folder and the command line of its run."""
    base = strip_options(argv, SWEEP_OPTIONS)
    plan = []
    for s in seeds:
        out = seed_folder(sweep, s).resolve()
        seed_argv = [*base, "--seed", str(s), "--out", str(out)]
        if (out / CONFIG_NAME).exists():
            if not force:
                raise ConfigError(f"{out} already holds a run ({CONFIG_NAME}); choose another --out, pass --force, "
                                  f"or continue the sweep with --resume {sweep}")
            seed_argv.append("--force")
        plan.append({"seed": s, "run": str(out), "argv": seed_argv, "action": "train", "status": "pending"})
    return plan


def _latest_model(run: Path, algo: str) -> tuple[Path | None, int]:
    """The saved model of ``run`` with the most steps (``final_model.zip`` first on a tie:
    its statistics are saved with it) and its step count."""
    best, steps = None, -1
    cands = [run / "final_model.zip", *sorted((run / "checkpoints").glob("rl_model_*_steps.zip"))]
    for c in cands:
        if not c.is_file() or (c.parent.name == "checkpoints" and not _CKPT.match(c.name)):
            continue
        try:
            n = checkpoint_timesteps(c, algo)
        except ConfigError:
            continue  # a torn or foreign file: not a candidate
        if n > steps:
            best, steps = c, n
    return best, steps


def plan_resume(sweep: Path, timesteps: int | None, passthrough: list[str]) -> tuple[dict, list[dict]]:
    """The manifest of ``sweep`` and one entry per seed: ``skip`` (done), ``resume`` (from
    its latest model) or ``train`` (again from its own command line)."""
    manifest = _read_yaml(sweep / SWEEP_NAME)
    if not isinstance(manifest, dict) or not isinstance(manifest.get("seeds"), list):
        raise ConfigError(f"{sweep / SWEEP_NAME} is not a train.py sweep manifest")
    plan = []
    for entry in manifest["seeds"]:
        s, run = int(entry["seed"]), Path(entry["run"])
        cfg = _read_yaml(run / CONFIG_NAME)
        target = timesteps if timesteps is not None else (cfg or {}).get("n_timesteps")
        model, done = _latest_model(run, (cfg or {}).get("algo", "ppo")) if cfg else (None, -1)
        item = {"seed": s, "run": str(run), "status": "pending"}
        if model is not None and target is not None and done >= target:
            item.update(action="skip", argv=None, num_timesteps=done, status="completed",
                        note=f"already at {done} >= {target} steps")
        elif model is not None:
            argv = ["--resume", str(model), *passthrough]
            if timesteps is not None:
                argv += ["--timesteps", str(timesteps)]
            item.update(action="resume", argv=argv, resumed_from=str(model), at_timesteps=done)
        else:
            argv = list(entry["argv"])
            if timesteps is not None:
                argv = [*strip_options(argv, {"--timesteps": True}), "--timesteps", str(timesteps)]
            argv = [*strip_options(argv, {"--force": False}), "--force"]
            item.update(action="train", argv=argv)
        plan.append(item)
    return manifest, plan


# ---------------------------------------------------------------------------------- running
def _seed_result(run: Path) -> dict:
    res = _read_yaml(Path(run) / "result.yml") or {}
    return {k: res.get(k) for k in ("status", "num_timesteps", "target_timesteps", "steps_per_s", "wall_time_s",
                                    "error")}


@dataclasses.dataclass
class SeedTask:
    """One seed's run, as :func:`run_seed` trains it: its config (:meth:`RunConfig.to_dict`,
    complete and validated: built and checked by the sweep before any seed starts), its
    run folder, the checkpoint it resumes from (None: from scratch), whether the
    folder's previous run files are moved aside first (``force``), and SB3's verbosity
    and progress bar (None: when stderr is a terminal).  Plain data: it travels to a
    child process as JSON and to a Ray task as it is."""

    config: dict
    out: str
    resume: str | None = None
    force: bool = False
    verbose: int = 0
    progress: bool | None = None

    @classmethod
    def from_dict(cls, d: dict) -> SeedTask:
        return cls(**d)


def run_seed(task: SeedTask) -> dict:
    """Train one seed in this process (:func:`balance_env.agents.runs.run_training`);
    returns its exit code (0 completed, 130 interrupted, 2 refused: a bad config, a
    locked run folder; 1 any other error) and the error message."""
    try:
        result = run_training(RunConfig.from_dict(task.config), task.out, resume=task.resume, force=task.force,
                              progress=task.progress, verbose=task.verbose)
        code, error = (130 if result["status"] == "interrupted" else 0), None
    except KeyboardInterrupt:
        code, error = 130, "interrupted"
    except BalanceEnvError as exc:  # ConfigError, BalanceEnvLockedError: refused before anything was written
        code, error = 2, f"{type(exc).__name__}: {exc}"
    except Exception as exc:  # noqa: BLE001  (reported in the manifest, the sweep goes on)
        code, error = 1, f"{type(exc).__name__}: {exc}"
    return {"exit_code": code, "error": error, "out": task.out}


_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
#: The signal the kernel sends a seed when its parent goes (a check, then one ``sig`` of :func:`die_with_parent`).
PARENT_GONE_SIGNAL = getattr(signal, "SIGUSR2", None)


def die_with_parent(parent: int, sig: int = signal.SIGTERM, poll_s: float = 0.5) -> str:
    """Send this process ``sig`` once when its parent ``parent`` dies (a seed of a
    ``--workers N`` sweep: SIGTERM, so it saves its model and stops, as when the sweep
    itself hands it one).  Returns how it learns of it: ``"prctl+poll"`` or ``"poll"``.

    A daemon thread polls ``os.getppid()`` every ``poll_s`` s; on Linux
    ``prctl(PR_SET_PDEATHSIG)`` (through ``ctypes``) also has the kernel signal it at once
    (:data:`PARENT_GONE_SIGNAL`, whose handler checks the parent and sends ``sig``).  The
    kernel's signal alone is not enough: it comes when the parent's *thread* that started
    this process ends (a sweep starts its seeds from a pool of threads), so it can come
    twice, while the parent lives on (its thread's children go to a sibling thread), or
    not at all; the parent's pid is what is checked.  A parent already gone when this
    runs counts too."""
    once = threading.Lock()  # taken by the check that sends sig, never given back

    def check() -> bool:  # from the watcher thread or the signal handler (which may nest)
        if once.locked():
            return True
        if os.getppid() == parent:
            return False
        if once.acquire(blocking=False):
            os.kill(os.getpid(), sig)
        return True

    def watch() -> None:
        while not check():
            time.sleep(poll_s)

    how = "poll"
    if sys.platform.startswith("linux") and PARENT_GONE_SIGNAL is not None and \
            threading.current_thread() is threading.main_thread():
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            signal.signal(PARENT_GONE_SIGNAL, lambda signum, frame: check())
            if libc.prctl(_PR_SET_PDEATHSIG, int(PARENT_GONE_SIGNAL), 0, 0, 0) == 0:
                how = "prctl+poll"
        except (OSError, AttributeError, ValueError):
            pass
    threading.Thread(target=watch, name="watch-parent", daemon=True).start()
    return how


def child_main(argv: list[str]) -> int:
    """A seed in its own process: ``argv`` = [the sweep's pid, the :class:`SeedTask` as
    JSON].  Dies with the sweep (:func:`die_with_parent`); returns the exit code."""
    die_with_parent(int(argv[0]))
    return run_seed(SeedTask.from_dict(json.loads(argv[1])))["exit_code"]


_CHILD_CODE = ("import sys; from balance_env.agents.sweep import child_main; "
               "sys.exit(child_main(sys.argv[1:]))")


class _Children:
    """The seed processes of a ``--workers N`` sweep that are running now.  Each runs in
    its own session, so a Ctrl-C in the terminal reaches the sweep only, and the sweep
    hands every seed one SIGTERM (the run saves and stops, ``train.py``'s own handling).
    Each dies with the sweep (:func:`die_with_parent`): a sweep killed outright (``kill
    -9``) leaves no seed training on."""

    def __init__(self):
        self._lock = threading.Lock()
        self._procs: set[subprocess.Popen] = set()
        self.stopping = False

    def run(self, task: SeedTask, on_start=None) -> dict:
        with self._lock:
            if self.stopping:  # interrupted before this seed started: it stays pending
                return {"exit_code": None, "error": None, "out": None, "started": False}
            payload = json.dumps(dataclasses.asdict(task))
            proc = subprocess.Popen([sys.executable, "-c", _CHILD_CODE, str(os.getpid()), payload], text=True,
                                    start_new_session=True)
            self._procs.add(proc)
        if on_start is not None:
            on_start()
        try:
            rc = proc.wait()
        finally:
            with self._lock:
                self._procs.discard(proc)
        return {"exit_code": rc, "error": None if rc in (0, 130) else f"exit code {rc}", "out": None,
                "started": True}

    def stop(self) -> None:
        with self._lock:
            self.stopping = True
            for proc in self._procs:
                if proc.poll() is None:
                    proc.send_signal(signal.SIGTERM)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def check_ray() -> None:
    try:
        import ray  # noqa: F401
    except ImportError as exc:
        raise ConfigError(f"--backend ray needs Ray, which is not installed here ({exc}); pip install 'ray' "
                          f"or use --backend local") from exc


def _ray_runner(workers: int | None, address: str | None):
    import ray

    if not ray.is_initialized():
        address = address or os.environ.get("RAY_ADDRESS") or None
        kwargs = {"address": address} if address else {"num_cpus": workers} if workers else {}
        ray.init(include_dashboard=False, ignore_reinit_error=True, **kwargs)
    task = ray.remote(num_cpus=1, max_retries=0)(run_seed)

    def run_all(items: list[dict], tasks: dict[int, SeedTask], on_done) -> None:
        refs = {task.remote(tasks[it["seed"]]): it for it in items}
        for it in items:
            it["status"] = "running"
        pending = list(refs)
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=1)
                it = refs[ready[0]]
                try:
                    r = ray.get(ready[0])
                except Exception as exc:  # noqa: BLE001  (a worker died: reported per seed)
                    r = {"exit_code": 1, "error": f"{type(exc).__name__}: {exc}"}
                on_done(it, r)
        except KeyboardInterrupt:
            for ref in pending:  # a KeyboardInterrupt in the task: the run saves and stops
                ray.cancel(ref)
            for ref in pending:
                try:
                    r = ray.get(ref)
                except Exception as exc:  # noqa: BLE001
                    r = {"exit_code": 130, "error": f"{type(exc).__name__}: {exc}"}
                on_done(refs[ref], r)
            raise

    return run_all


def _write(sweep: Path, manifest: dict) -> None:
    atomic_write_text(sweep / SWEEP_NAME, dump_yaml(manifest))


#: What a sweep folder's lock says its holder writes there.
SWEEP_LOCK_WHAT = "a seed sweep (train.py --seeds: sweep.yml)"


def run_sweep(manifest: dict, plan: list[dict], sweep: Path, backend: str, workers: int,
              ray_address: str | None = None, tasks: dict[int, SeedTask] | None = None) -> int:
    """Run the plan, keeping ``SWEEP/sweep.yml`` up to date; returns the exit code (0 all
    seeds completed, 130 interrupted, 1 a seed failed).  ``tasks``: seed -> its
    :class:`SeedTask`, for every plan entry that is not skipped.

    Holds the lock of ``sweep`` throughout, and first checks that no live process holds
    the lock of any seed's run folder (a seed of a killed sweep still training, a
    ``train.py`` run into one of them): either is a
    :class:`~balance_env.errors.BalanceEnvLockedError` naming its pid, raised before
    anything is written.  Each seed's run takes its own folder's lock."""
    tasks = dict(tasks or {})
    missing = [it["seed"] for it in plan if it["action"] != "skip" and it["seed"] not in tasks]
    if missing:
        raise ConfigError(f"run_sweep: no SeedTask for seed(s) {', '.join(map(str, missing))}")
    sweep = Path(sweep)
    with folder_lock(sweep, SWEEP_LOCK_WHAT, hint=f"or resume it with train.py --resume {sweep} once it has stopped"):
        for it in plan:
            probe_unlocked(it["run"], hint=f"then resume the sweep with train.py --resume {sweep}")
        return _run_locked(manifest, plan, sweep, backend, workers, ray_address, tasks)


def _run_locked(manifest: dict, plan: list[dict], sweep: Path, backend: str, workers: int,
                ray_address: str | None, tasks: dict[int, SeedTask]) -> int:
    manifest["seeds"] = plan
    manifest["status"] = "running"
    _write(sweep, manifest)

    def done(item: dict, r: dict) -> None:
        res = _seed_result(Path(item["run"]))
        status = res.get("status") or "error"
        if r.get("exit_code") not in (0, 130) and status != "interrupted":
            status = "error"
        item.update(status=status, exit_code=r.get("exit_code"), finished=_now(),
                    num_timesteps=res.get("num_timesteps"), steps_per_s=res.get("steps_per_s"),
                    error=r.get("error") or res.get("error"))
        _write(sweep, manifest)
        print(f"seed {item['seed']}: {status}, {res.get('num_timesteps')} steps ({item['run']})", flush=True)

    todo = [it for it in plan if it["action"] != "skip"]
    for it in plan:
        if it["action"] == "skip":
            print(f"seed {it['seed']}: skipped, {it.get('note')} ({it['run']})", flush=True)
    interrupted = False
    lock = threading.Lock()
    handlers = {}
    if threading.current_thread() is threading.main_thread():  # SIGTERM stops a sweep as Ctrl-C does
        handlers = {sig: signal.signal(sig, h) for sig, h in ((signal.SIGINT, signal.default_int_handler),
                                                             (signal.SIGTERM, _raise_interrupt))}
    try:
        if backend == "ray":
            _ray_runner(workers if workers > 1 else None, ray_address)(todo, tasks, done)
        elif workers <= 1:
            for it in todo:
                it["status"] = "running"
                _write(sweep, manifest)
                r = run_seed(tasks[it["seed"]])
                done(it, r)
                if r["exit_code"] == 130:
                    interrupted = True
                    break
        else:
            children = _Children()

            def started(it: dict) -> None:
                with lock:
                    it["status"] = "running"
                    _write(sweep, manifest)

            handled: set[int] = set()
            with ThreadPoolExecutor(max_workers=workers) as pool:
                futures = [(it, pool.submit(children.run, tasks[it["seed"]], lambda it=it: started(it)))
                           for it in todo]
                try:
                    for it, f in futures:
                        r = f.result()
                        with lock:
                            done(it, r)
                        handled.add(id(it))
                except KeyboardInterrupt:
                    interrupted = True
                    print("sweep interrupted: stopping the running seeds (each saves its model)", flush=True)
                    children.stop()
                    for it, f in futures:
                        r = f.result()  # the seeds that were running finish their save
                        if r["started"] and id(it) not in handled:
                            with lock:
                                done(it, r)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for sig, previous in handlers.items():
            signal.signal(sig, previous)
    statuses = [it["status"] for it in plan]
    if all(s == "completed" for s in statuses):
        manifest["status"] = "completed"
    elif interrupted or "interrupted" in statuses or "pending" in statuses or "running" in statuses:
        manifest["status"] = "interrupted"
    else:
        manifest["status"] = "error"
    manifest["finished"] = _now()
    manifest["num_timesteps"] = sum(int(it.get("num_timesteps") or 0) for it in plan)
    _write(sweep, manifest)
    print(f"sweep {manifest['status']}: " + ", ".join(f"seed {it['seed']} {it['status']}" for it in plan) +
          f"; manifest {sweep / SWEEP_NAME}", flush=True)
    return {"completed": 0, "interrupted": 130}.get(manifest["status"], 1)


def new_manifest(argv: list[str], seeds: list[int], backend: str, workers: int) -> dict:
    return {"kind": "train.py seed sweep", "command": shlex.join(["train.py", *argv]), "argv": list(argv),
            "seed_list": list(seeds), "backend": backend, "workers": workers, "created": _now(),
            "status": "pending", "seeds": []}
