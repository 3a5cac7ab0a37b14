"""A suite's results folder: ``manifest.json`` and ``episodes.jsonl``, read strictly,
written by one process at a time.

The manifest names the suite, seed, robot (its registered name), scenario list and its
SHA-256, the hash of the code
that decides results (:func:`code_hash`), the versions of the libraries that do
(:func:`library_versions`), the environment's dynamics version and ids
(:func:`env_version`: ``balance_env.ENV_VERSION``, the ``-vN`` of the registered ids,
bumped when what they simulate changes) and the agent options of the run; ``--resume``
continues a folder only when all of them agree (a manifest without an environment
version counts as version 0).  Every line of ``episodes.jsonl`` is checked
(:func:`read_records`): it must be one JSON record of this scenario list, of a scenario
index in it and matching it, carrying its digest, and no (controller, index) pair may
appear twice, and every field must have its type (:data:`FIELD_TYPES`: ``fallen`` true or
false, the metrics numbers, ...); anything else is an error naming the file, the line and,
for a field of the wrong type, the field.  Only a torn *last* line (no final newline, as a
kill mid-write leaves it) is discarded, when the file is next appended to.

**Full disks.**  A record whose write or fsync fails (the disk full) is cut off again and
the error, a :class:`~balance_env.fileio.BalanceEnvWriteError`, names the episodes file:
nothing half-written stays in it; the manifest is written atomically (all or nothing).

**Digests.**  Every record carries ``"digest"``: :func:`record_digest`, the first 16 hex
digits of the SHA-256 of the manifest's scenario hash and the record's canonical JSON
(sorted keys, no spaces) without that field.  It is a checksum, not a signature: it finds
a record changed by accident or by hand (a result edited, a line cut short and completed,
a line pasted from a folder of another scenario list), not a deliberate forgery, which
anyone who can edit the file can make by recomputing it.  It depends only on the record,
so two runs of the same inputs still write byte-identical lines.  It is required: a
record without one is refused (records written before digests existed are of older code,
whose folders ``--resume`` refuses anyway, by :func:`code_hash`).  :func:`read_records`
returns the records without it, so it enters no statistics and no report.

**Locks.**  A process writing a folder holds its lock (:meth:`ResultsFolder.lock`,
:func:`balance_env.fileio.folder_lock`: ``fcntl.flock`` on ``<folder>/.lock``, which
names the holder's pid) from before the folder is checked until its summary is written;
a second writer is refused with a :class:`~balance_env.errors.BalanceEnvLockedError`
naming that pid.  :meth:`ResultsFolder.open` itself takes no lock (the check it makes only
holds for a caller that has taken it).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.metadata
import json
import os
import platform
from collections.abc import Sequence
from pathlib import Path
from typing import IO, Any

from .. import STAND_ID, WALK_ID
from ..env import ENV_VERSION
from ..errors import BalanceEnvFileError, BalanceEnvValueError
from ..fileio import atomic_write, folder_lock, write_error
from ..robot import DEFAULT_ROBOT
from .suites import Scenario

__all__ = [
    "PRESENTATION_ONLY", "VERSIONED", "code_hash", "library_versions", "env_version", "make_manifest", "ResultsFolder",
    "read_records", "record_digest", "DIGEST_KEY", "FIELD_TYPES",
]

#: Package files that only draw or write up results: they do not enter :func:`code_hash`.
PRESENTATION_ONLY = frozenset({"plots.py", "paper.py", "render.py", "benchmark/report.py"})
#: Distributions whose versions ``manifest.json`` records (``python`` too).
VERSIONED = ("mujoco", "numpy", "numba", "torch", "stable-baselines3")
_COMMON_KEYS = ("scenario_hash", "suite", "controller", "index", "level", "pattern", "pushes", "fallen")
_EPISODE_KEYS = ("time_of_fall", "sim_unstable", "max_com_error", "min_zmp_margin", "peak_joint_torque")
_ENVELOPE_KEYS = ("critical_impulse", "direction", "evaluations")
#: The field of a record that holds its :func:`record_digest`.
DIGEST_KEY = "digest"
#: The type of each field of a record, as JSON names it: ``"string"``, ``"integer"``,
#: ``"number"`` (an integer or a float, not a boolean), ``"boolean"``, ``"list"``; with
#: ``" or null"`` where the field may be null.
FIELD_TYPES = {
    "scenario_hash": "string", "suite": "string", "controller": "string", "index": "integer",
    "level": "number or null", "pattern": "string", "pushes": "list", "fallen": "boolean",
    "time_of_fall": "number or null", "sim_unstable": "boolean", "max_com_error": "number",
    "min_zmp_margin": "number or null", "peak_joint_torque": "number",
    "critical_impulse": "number", "direction": "number", "evaluations": "integer",
}
_JSON_NAMES = {"string": "a string", "integer": "an integer", "number": "a number", "boolean": "true or false",
               "list": "a list"}


def _is_type(value, kind: str) -> bool:
    base, _, null = kind.partition(" or ")
    if value is None:
        return bool(null)
    if base == "boolean":
        return isinstance(value, bool)
    if isinstance(value, bool):  # JSON's true/false is no number
        return False
    return isinstance(value, {"string": str, "integer": int, "number": (int, float), "list": list}[base])


def _json_type(value) -> str:
    """What JSON calls the type of ``value``."""
    for t, name in ((type(None), "null"), (bool, "a boolean"), (str, "a string"), ((int, float), "a number"),
                    (list, "a list"), (dict, "an object")):
        if isinstance(value, t):
            return name
    return type(value).__name__


def _check_types(rec: dict, where: str) -> None:
    for key, kind in FIELD_TYPES.items():
        if key in rec and not _is_type(rec[key], kind):
            base, _, null = kind.partition(" or ")
            want = _JSON_NAMES[base] + (" or null" if null else "")
            got = repr(rec[key])
            got = got if len(got) <= 60 else got[:57] + "..."
            raise BalanceEnvValueError(
                f"{where}: field {key!r} must be {want}, got {got} ({_json_type(rec[key])}): the line was "
                "changed by hand or written by another program; refusing to count it: remove the line (--resume "
                "reruns it) or use another --out")


def code_hash() -> str:
    """Hash of the package's sources and assets that decide results (every ``*.py``
    under ``balance_env/`` but :data:`PRESENTATION_ONLY`, and the MJCF assets):
    results from other code are stale."""
    root = Path(__file__).resolve().parents[1]
    files = [p for p in root.rglob("*.py") if p.relative_to(root).as_posix() not in PRESENTATION_ONLY
             and "__pycache__" not in p.parts]
    h = hashlib.sha256()
    for p in sorted(files + list(root.glob("assets/*.xml"))):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def machine_fingerprint() -> str:
    """The machine's kind, as far as bit-identical floats depend on it: the architecture,
    the CPU model and a digest of its feature flags (MuJoCo and NumPy pick SIMD paths by
    them; the same code and libraries gave other last bits on another CPU, 2026-12-22)."""
    model, flags = "", ""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                key, _, value = line.partition(":")
                key = key.strip()
                if key == "model name" and not model:
                    model = value.strip()
                elif key in ("flags", "Features") and not flags:
                    flags = " ".join(sorted(value.split()))
                if model and flags:
                    break
    except OSError:  # not Linux: the platform's word for the processor
        model = platform.processor()
    digest = hashlib.sha256(flags.encode()).hexdigest()[:12] if flags else "no-flags"
    return f"{platform.machine()} {model} flags:{digest}"


def library_versions(extra: Sequence[str] = ()) -> dict[str, str | None]:
    """Python's version and those of :data:`VERSIONED` and ``extra`` (``None``: not installed)."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for dist in (*VERSIONED, *extra):
        try:
            out[dist] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            out[dist] = None
    return out


def env_version() -> dict:
    """The environment's dynamics version and its registered ids, as the manifest records them."""
    return {"version": ENV_VERSION, "ids": [STAND_ID, WALK_ID]}


def make_manifest(suite: str, seed: int, episodes: int, scenarios: Sequence[Scenario], scenario_list_hash: str,
                  agent_options: dict | None = None, agents: dict[str, str] | None = None,
                  robot: str = DEFAULT_ROBOT) -> dict:
    """The manifest of a run (what must agree for ``--resume`` to continue it);
    ``agents``: controller -> :func:`~balance_env.benchmark.runner.agent_fingerprint`;
    ``robot``: the robot's registered name (:func:`balance_env.robot.robot_name`)."""
    return {"suite": suite, "seed": seed, "episodes": episodes, "robot": robot, "scenario_hash": scenario_list_hash,
            "code": code_hash(), "versions": library_versions(), "env": env_version(),
            "agent_options": dict(agent_options or {"action_mode": None, "env_kwargs": None}),
            "agents": dict(agents or {}), "scenarios": [s.as_dict() for s in scenarios]}


def record_digest(rec: dict, scenario_list_hash: str) -> str:
    """The digest a record carries (in :data:`DIGEST_KEY`): the first 16 hex digits of the
    SHA-256 of ``scenario_list_hash``, a newline and the record's canonical JSON (sorted
    keys, no spaces, ASCII) without :data:`DIGEST_KEY`.  A record read back from its JSON
    line gives the digest it was written with (floats round-trip exactly)."""
    body = {k: v for k, v in rec.items() if k != DIGEST_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(f"{scenario_list_hash}\n{text}".encode()).hexdigest()[:16]


def _where(path: Path, line: int) -> str:
    return f"{path}, line {line}"


def _check_record(rec: Any, where: str, scenarios: dict[int, Scenario], h: str) -> dict:
    if not isinstance(rec, dict):
        raise BalanceEnvValueError(f"{where}: expected a JSON object (one episode record), got "
                                   f"{type(rec).__name__}")
    envelope = "critical_impulse" in rec
    missing = [k for k in (*_COMMON_KEYS, *(_ENVELOPE_KEYS if envelope else _EPISODE_KEYS)) if k not in rec]
    if missing:
        raise BalanceEnvValueError(f"{where}: not an episode record, missing {missing}")
    _check_types(rec, where)  # before the digest: a changed field is named, and a foreign writer's digest is no help
    if rec["scenario_hash"] != h:
        raise BalanceEnvValueError(f"{where} holds results of another scenario list ({str(rec['scenario_hash'])[:12]}"
                                   f" vs {h[:12]}); refusing to mix them: use another --out")
    idx = rec["index"]
    sc = scenarios.get(idx)
    if sc is None:
        raise BalanceEnvValueError(f"{where}: scenario index {idx} is not in the scenario list (0 to "
                                   f"{len(scenarios) - 1}); remove the line or use another --out")
    if (rec["suite"], rec["level"], rec["pattern"], rec["pushes"]) != (sc.suite, sc.level, sc.pattern,
                                                                       [dict(p) for p in sc.pushes]):
        raise BalanceEnvValueError(f"{where}: the record's suite/level/pattern/pushes do not match scenario {idx}")
    digest = rec.get(DIGEST_KEY)
    if digest is None:
        raise BalanceEnvValueError(f"{where}: the record has no {DIGEST_KEY!r} (written by hand or by older code); "
                                   "refusing to trust it: remove the line (--resume reruns it) or use another --out")
    if digest != record_digest(rec, h):
        raise BalanceEnvValueError(f"{where}: the record does not match its digest ({str(digest)[:16]!r}): it was "
                                   "changed after it was written; refusing to count it: remove the line (--resume "
                                   "reruns it) or use another --out")
    return {k: v for k, v in rec.items() if k != DIGEST_KEY}


def read_records(path: Path, scenarios: Sequence[Scenario], scenario_list_hash: str) -> tuple[list[dict], int]:
    """The records of an episodes file and the length in bytes of its complete lines
    (a torn last line, without its newline, is left out).  Raises
    :class:`~balance_env.errors.BalanceEnvValueError` naming the file and line for a
    line that is not UTF-8, not JSON, not a record of this scenario list, without its
    digest or not matching it (:func:`record_digest`), or that repeats an earlier line's
    (controller, index).  The records are returned without their digests."""
    path = Path(path)
    if not path.exists():
        return [], 0
    data = path.read_bytes()
    keep = len(data) if not data or data.endswith(b"\n") else data.rfind(b"\n") + 1
    by_index = {s.index: s for s in scenarios}
    out: list[dict] = []
    seen: dict[tuple[str, int], int] = {}
    for n, raw in enumerate(data[:keep].split(b"\n")[:-1], start=1):
        if not raw.strip():
            continue
        where = _where(path, n)
        try:
            rec = json.loads(raw.decode("utf-8"))
        except UnicodeDecodeError as exc:
            raise BalanceEnvValueError(f"{where}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
        except json.JSONDecodeError as exc:
            raise BalanceEnvValueError(f"{where}: not JSON ({exc.msg}, column {exc.colno}): {raw[:60]!r}") from exc
        rec = _check_record(rec, where, by_index, scenario_list_hash)
        key = (rec["controller"], rec["index"])
        if key in seen:
            raise BalanceEnvValueError(f"{where} repeats controller {key[0]!r}, index {key[1]} of line {seen[key]}: "
                                       "it would be counted twice; remove one of the two lines")
        seen[key] = n
        out.append(rec)
    return out, keep


class ResultsFolder:
    """``folder`` for one suite's run: :meth:`lock` makes it one writer's, :meth:`open`
    checks it (no writes), :meth:`append` writes the manifest if new and opens the episodes
    file for fsync'ed appends, :meth:`write_record` appends one record with its digest."""

    def __init__(self, folder: Path | str, manifest: dict, scenarios: Sequence[Scenario]):
        self.folder = Path(folder)
        self.manifest, self.scenarios = manifest, list(scenarios)
        self.manifest_path = self.folder / "manifest.json"
        self.episodes_path = self.folder / "episodes.jsonl"
        self.records: list[dict] = []
        self._keep = 0
        self._write = True

    def _read_manifest(self) -> dict:
        p = self.manifest_path
        try:
            old = json.loads(p.read_text(encoding="utf-8"))
        except UnicodeDecodeError as exc:
            raise BalanceEnvValueError(f"{p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from exc
        except json.JSONDecodeError as exc:
            raise BalanceEnvValueError(f"{p}, line {exc.lineno}: not JSON ({exc.msg}); the folder's manifest is "
                                       "broken: use another --out") from exc
        except OSError as exc:
            raise BalanceEnvFileError(f"{p} cannot be read: {exc}") from exc
        missing = [k for k in ("scenario_hash", "code") if not isinstance(old, dict) or k not in old]
        if missing:
            raise BalanceEnvValueError(f"{p} is not a benchmark manifest (missing {missing}): use another --out")
        return old

    def _check_base(self) -> None:
        d = base = self.folder
        while not base.exists() and base != base.parent:
            base = base.parent
        if not base.is_dir():
            raise BalanceEnvFileError(f"{base} is not a folder: cannot hold results ({d})")
        if not os.access(base, os.W_OK):
            raise BalanceEnvFileError(f"{base} is not writable: cannot hold results ({d})")

    def lock(self):
        """A context manager holding the folder's lock (:func:`~balance_env.fileio.folder_lock`;
        the folder is created, and removed again on release if nothing was written): take it
        before :meth:`open` and hold it until the last write.  A folder another process
        holds is a :class:`~balance_env.errors.BalanceEnvLockedError` naming its pid."""
        self._check_base()
        return folder_lock(self.folder, "results", hint="or use another --out")

    def open(self, resume: bool) -> list[dict]:
        """Check the folder against the manifest; the records already there (``resume``)."""
        d, new = self.folder, self.manifest
        self._check_base()
        if self.manifest_path.exists():
            old = self._read_manifest()
            if not resume:
                raise BalanceEnvValueError(f"{d} already holds results; pass --resume to continue them or choose "
                                           "another --out")
            old_robot, new_robot = old.get("robot", DEFAULT_ROBOT), new.get("robot", DEFAULT_ROBOT)
            if old_robot != new_robot:
                raise BalanceEnvValueError(f"{d} holds results of robot {old_robot!r}, this run is for "
                                           f"{new_robot!r}: use another --out")
            if old["scenario_hash"] != new["scenario_hash"]:
                raise BalanceEnvValueError(
                    f"{d} holds another scenario list (hash {str(old['scenario_hash'])[:12]}, this run "
                    f"{new['scenario_hash'][:12]}: suite/seed/episodes differ); refusing to compare: use another --out")
            old_env = old.get("env") or {"version": 0, "ids": None}
            if old_env != new["env"]:
                raise BalanceEnvValueError(
                    f"{d} holds results of environment version {old_env.get('version')} (ids {old_env.get('ids')}); "
                    f"this is version {new['env']['version']} ({', '.join(new['env']['ids'])}): the dynamics differ, "
                    "refusing to mix them: use another --out")
            if old["code"] != new["code"]:
                raise BalanceEnvValueError(f"{d} was produced by other code ({old['code']} vs {new['code']}); its "
                                           "results would be stale: use another --out")
            if old.get("versions") != new["versions"]:
                raise BalanceEnvValueError(f"{d} was produced with other library versions "
                                           f"({_version_diff(old.get('versions'), new['versions'])}); refusing to "
                                           "mix them: use another --out")
            if old.get("agent_options") != new["agent_options"]:
                raise BalanceEnvValueError(f"{d} was produced with agent options {old.get('agent_options')}, this run "
                                           f"has {new['agent_options']}: use another --out")
            old_agents = old.get("agents") or {}
            changed = sorted(c for c in set(old_agents) & set(new["agents"]) if old_agents[c] != new["agents"][c])
            if changed:
                raise BalanceEnvValueError(f"{d} holds results of other model files for {', '.join(changed)} (the "
                                           "agent was retrained or replaced): use another --out")
            merged = {**old_agents, **new["agents"]}
            self._write = merged != old_agents  # a controller added: the manifest is rewritten with it
            new["agents"] = merged
        elif self.episodes_path.exists():
            raise BalanceEnvFileError(f"{self.episodes_path} exists but {self.manifest_path.name} does not: results "
                                      "of unknown origin; refusing to append to them: use another --out")
        if resume:
            self.records, self._keep = read_records(self.episodes_path, self.scenarios, new["scenario_hash"])
        return self.records

    def append(self) -> IO[str]:
        """The episodes file opened for appending (the manifest written first if new, a
        torn last line cut off).  A failed write (the disk full) is a
        :class:`~balance_env.fileio.BalanceEnvWriteError` naming the file."""
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise write_error(self.folder, exc, "the results folder") from exc
        if self._write:
            atomic_write(self.manifest_path, json.dumps(self.manifest, indent=1))
            self._write = False
        try:
            if self.episodes_path.exists() and self.episodes_path.stat().st_size != self._keep:
                with open(self.episodes_path, "r+b") as f:
                    f.truncate(self._keep)
            return open(self.episodes_path, "a", encoding="utf-8")
        except OSError as exc:
            raise write_error(self.episodes_path, exc, "the episode records") from exc

    def write_record(self, f: IO[str], rec: dict) -> None:
        """One record as one line, with its :func:`record_digest` (in :data:`DIGEST_KEY`,
        last), written straight to the file (``f``: from :meth:`append`) and fsync'ed;
        ``rec`` itself is left as it is.  If the write or the fsync fails (the disk full),
        the file is cut back to where the line began (nothing half-written, nothing not on
        disk is counted) and the error is a :class:`~balance_env.fileio.BalanceEnvWriteError`
        naming the file; the records before it are kept."""
        text = json.dumps({k: v for k, v in rec.items() if k != DIGEST_KEY})
        body = json.loads(text)  # the digest of what a reader will parse (a tuple is a list there, ...)
        line = json.dumps({**body, DIGEST_KEY: record_digest(body, self.manifest["scenario_hash"])})
        data = memoryview((line + "\n").encode("utf-8"))
        try:
            f.flush()  # nothing of ours is buffered (the line goes to the descriptor); anything else's first
            fd = f.fileno()
            start = os.fstat(fd).st_size  # an append: the line starts at the end
        except OSError as exc:
            raise write_error(self.episodes_path, exc, "the episode records") from exc
        try:
            while data:  # not through f's buffer: a failed write must not be flushed again when f is closed
                data = data[os.write(fd, data):]
            os.fsync(fd)
        except OSError as exc:
            with contextlib.suppress(OSError):
                os.ftruncate(fd, start)
            raise write_error(self.episodes_path, exc, "the episode records") from exc


def _version_diff(old: dict | None, new: dict) -> str:
    if not isinstance(old, dict):
        return "the manifest records none"
    return ", ".join(f"{k} {old.get(k)} vs {new.get(k)} now" for k in sorted(set(old) | set(new))
                     if old.get(k) != new.get(k))
