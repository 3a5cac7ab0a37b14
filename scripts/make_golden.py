"""Write the golden episodes (``tests/golden/``): a permanent guard of behaviour (issue 20, item 13).

Three record sets, each one JSON line per record (sorted keys; floats as Python's ``json``
writes them, ``float.__repr__``, which round-trips exactly; non-finite floats as the
strings ``"nan"``, ``"inf"``, ``"-inf"``):

* ``controllers.jsonl``: every controller of :data:`balance_env.controllers.CONTROLLERS` ×
  every suite of :data:`balance_env.benchmark.suites.SUITES`, on the first and the last
  scenario of ``make_suite(suite, 1, seed=0)`` (one per level; for ``envelope`` a single
  :func:`~balance_env.benchmark.runner.run_episode` of its first (standing) and last
  (walking) scenario, not the bisection); every field ``run_episode`` returns, with the
  scenario's index and :func:`~balance_env.benchmark.suites.scenario_hash`.
* ``envs.jsonl``: every id registered under ``balance_env/`` × every action mode of
  :data:`balance_env.env.ACTION_MODES`: ``gym.make(id, action_mode=mode)``,
  ``reset(seed=0)``, ``action_space.seed(0)``, then up to :data:`ENV_STEPS` steps of
  ``action_space.sample() * ENV_ACTION_SCALE`` (the episode stops where it terminates or
  truncates); per step the SHA-256 of ``obs.tobytes()``, the reward, terminated and
  truncated; the info of the reset and of the last step (scalars as values, arrays and
  JSON-able containers as SHA-256 digests).  A combination the env refuses is recorded
  with the error it raised.
* ``agents.jsonl``: every bundled agent (``ppo:NAME``) on the first scenario of one suite
  of the pattern it was trained on (``*-levels`` for the agents of the ``-v0``/``-v1`` ids,
  ``*-model-push`` for those of the ``-v2`` ids, whose default world those suites
  simulate), and the runner's zero-action ``joint_residual`` on the first scenario of
  ``stand-levels`` and of ``walk-levels``, via ``run_episode``.
* ``controllers_added.jsonl``: the same records as ``controllers.jsonl`` for the
  controllers of :data:`ADDED_CONTROLLERS`, named after ``controllers.jsonl`` was made
  and recorded at a later commit (its own ``controllers_added.header.json``);
  ``controllers.jsonl`` holds every other controller of ``CONTROLLERS``.

``header.json`` names the commit the files were made at, the library versions
(:func:`balance_env.benchmark.store.library_versions` plus gymnasium and scipy), the
command and the parameters.  ``tests/test_golden.py`` recomputes every record with the
code at hand (with the functions of this file) and compares them field by field.

Usage (see docs/golden.md)::

    python scripts/make_golden.py --out tests/golden          # after a deliberate change
    python scripts/make_golden.py --out DIR --only envs       # one record set (no header)
    python scripts/make_golden.py --out tests/golden --only controllers_added  # with its header

It runs one process, one episode at a time.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import subprocess
import sys
import time
import warnings
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import balance_env.agents
import gymnasium as gym
import numpy as np
import yaml
from balance_env.agents import bundled_agents

import balance_env
from balance_env.benchmark.runner import run_episode
from balance_env.benchmark.store import library_versions, machine_fingerprint
from balance_env.benchmark.suites import SUITES, make_suite, scenario_hash
from balance_env.controllers import CONTROLLERS
from balance_env.env import ACTION_MODES

FORMAT = 1
SUITE_SEED = 0
SUITE_EPISODES = 1
#: Scenarios per suite: the first and the last of ``make_suite(suite, 1, seed=0)``.
SCENARIOS_PER_SUITE = 2
ENV_SEED = 0
ENV_STEPS = 250
#: Full-range actions: no combination falls at once (the joint-offset modes fall after
#: 46-216 steps, the balancer modes stand through the first push; docs/golden.md).
ENV_ACTION_SCALE = 1.0
#: Versions recorded beside ``library_versions()``: they decide results too (gymnasium's
#: action-space sampling, scipy in the pattern generator).
EXTRA_VERSIONED = ("gymnasium", "scipy")
SETS = ("controllers", "envs", "agents", "controllers_added")
#: Controllers recorded in ``controllers_added.jsonl`` (with their own header), not in
#: ``controllers.jsonl``: named after that file was made, so recorded at a later commit.
ADDED_CONTROLLERS = ("cog_jacobian_compliant", "cog_jacobian_damped")
#: The record sets with a header of their own (``<set>.header.json``), written with them.
OWN_HEADER_SETS = ("controllers_added",)


def header_name(record_set: str) -> str:
    """The header file of a record set: ``header.json``, or its own."""
    return f"{record_set}.header.json" if record_set in OWN_HEADER_SETS else "header.json"


# ---------------------------------------------------------------------- values
def canon(value: Any) -> Any:
    """``value`` as the JSON the golden files hold: numpy scalars and arrays to Python,
    tuples to lists, non-finite floats to ``"nan"``/``"inf"``/``"-inf"``."""
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        x = float(value)
        return x if math.isfinite(x) else repr(x)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, dict):
        return {str(k): canon(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canon(v) for v in value]
    if isinstance(value, np.ndarray):
        return canon(value.tolist())
    raise TypeError(f"no golden form for {type(value).__name__}: {value!r}")


def dumps(record: dict) -> str:
    """One JSON line of a record (sorted keys, no NaN)."""
    return json.dumps(canon(record), sort_keys=True, separators=(",", ":"), allow_nan=False, ensure_ascii=True)


def roundtrip(record: dict) -> dict:
    """``record`` as it reads back from its golden line."""
    return json.loads(dumps(record))


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _digest(value: Any) -> str | None:
    """SHA-256 of an info value that is not a scalar: an array's dtype, shape and bytes,
    else the canonical JSON of a container (None: no deterministic form)."""
    if isinstance(value, np.ndarray):
        return sha256(f"{value.dtype.str}{value.shape}".encode() + np.ascontiguousarray(value).tobytes())
    try:
        return sha256(dumps({"v": value}).encode())
    except (TypeError, ValueError):
        return None


def info_record(info: dict) -> dict:
    """The info of a step: its keys, scalar values, and digests of the rest."""
    scalars, digests = {}, {}
    for k, v in info.items():
        if isinstance(v, (bool, int, float, np.bool_, np.integer, np.floating)):
            scalars[k] = canon(v)
        else:
            d = _digest(v)
            digests[k] = d if d is not None else f"<{type(v).__name__}>"
    return {"keys": sorted(info), "scalars": scalars, "digests": digests}


# ---------------------------------------------------------------------- selections
def versions() -> dict:
    """The library versions and the machine's kind (:func:`machine_fingerprint`): floats
    are bit-identical only where all of them are the header's."""
    return {**library_versions(EXTRA_VERSIONED), "machine": machine_fingerprint()}


def suite_scenarios(suite: str) -> list:
    """The golden scenarios of ``suite``: the first and the last of its small list."""
    scenarios = make_suite(suite, SUITE_EPISODES, seed=SUITE_SEED)
    picks = sorted({0, len(scenarios) - 1})[:SCENARIOS_PER_SUITE]
    return [scenarios[k] for k in picks]


def scenario_at(suite: str, index: int):
    """Scenario ``index`` of ``make_suite(suite, 1, seed=0)`` (None if there is none)."""
    scenarios = make_suite(suite, SUITE_EPISODES, seed=SUITE_SEED)
    return scenarios[index] if 0 <= index < len(scenarios) else None


def registered_ids() -> list[str]:
    return sorted(k for k in gym.registry if k.startswith("balance_env/"))


def agent_cases() -> list[tuple[str, str]]:
    """(controller, suite) of every runner-env episode: each bundled agent on a suite of
    its pattern, then ``joint_residual`` standing and walking."""
    out = []
    for name, model in sorted(bundled_agents().items()):
        cfg = yaml.safe_load((model.parent / "config.yml").read_text()) or {}
        env_id = str(cfg.get("env_id", ""))
        pattern = "stand" if "Stand" in env_id else "walk"
        kind = "model-push" if env_id.endswith("-v2") else "levels"
        out.append((f"{cfg.get('algo', 'ppo')}:{name}", f"{pattern}-{kind}"))
    out += [("joint_residual", "stand-levels"), ("joint_residual", "walk-levels")]
    return out


# ---------------------------------------------------------------------- records
def episode_record(controller: str, suite: str, sc) -> dict:
    """One ``run_episode`` record: the controller, suite, scenario index and hash, and
    every field the runner returns (under ``result``)."""
    result = run_episode(controller, sc)
    return {"controller": controller, "suite": suite, "index": sc.index, "scenario_hash": scenario_hash([sc]),
            "result": result}


def env_record(env_id: str, mode: str) -> dict:
    """The seeded rollout of ``env_id`` in ``mode`` (or the error making it raised)."""
    rec: dict[str, Any] = {"id": env_id, "action_mode": mode}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            env = gym.make(env_id, action_mode=mode)
        except Exception as exc:  # noqa: BLE001  (what the env refuses is the record)
            rec["refused"] = f"{type(exc).__name__}: {exc}"
            return rec
        try:
            obs, info = env.reset(seed=ENV_SEED)
            env.action_space.seed(ENV_SEED)
            rec["obs"] = {"dtype": obs.dtype.str, "shape": list(obs.shape)}
            rec["reset"] = {"obs_sha256": sha256(obs.tobytes()), "info": info_record(info)}
            steps = []
            for _ in range(ENV_STEPS):
                action = env.action_space.sample() * ENV_ACTION_SCALE
                obs, reward, terminated, truncated, info = env.step(action)
                steps.append([sha256(obs.tobytes()), canon(float(reward)), bool(terminated), bool(truncated)])
                if terminated or truncated:
                    break
            rec["steps"] = steps
            rec["final_info"] = info_record(info)
        finally:
            env.close()
    return rec


def controller_records(controllers=None, suites=None) -> Iterator[dict]:
    """The ``controllers.jsonl`` records: every controller of ``CONTROLLERS`` but the
    :data:`ADDED_CONTROLLERS` (or those given) × every suite (or those given)."""
    for controller in controllers or [c for c in CONTROLLERS if c not in ADDED_CONTROLLERS]:
        for suite in suites or SUITES:
            for sc in suite_scenarios(suite):
                yield episode_record(controller, suite, sc)


def added_controller_records() -> Iterator[dict]:
    """The ``controllers_added.jsonl`` records: :data:`ADDED_CONTROLLERS` × every suite."""
    return controller_records(ADDED_CONTROLLERS)


def env_records() -> Iterator[dict]:
    for env_id in registered_ids():
        for mode in ACTION_MODES:
            yield env_record(env_id, mode)


def agent_records() -> Iterator[dict]:
    for controller, suite in agent_cases():
        yield episode_record(controller, suite, suite_scenarios(suite)[0])


# ---------------------------------------------------------------------- provenance
def source_root() -> Path:
    """The repository whose ``balance_env`` is imported; refuses a ``balance_env.agents``
    from another tree (an editable install's finder maps it to its own checkout when
    ``PYTHONPATH`` points at a tree without ``balance_env/agents``)."""
    root = Path(balance_env.__file__).resolve().parent.parent
    agents_dir = Path(balance_env.agents.__file__).resolve().parent
    if agents_dir != root / "agents" and agents_dir != root / "balance_env" / "agents":
        raise SystemExit(f"balance_env is imported from {root} but balance_env.agents from {agents_dir}: "
                         f"link {root}/balance_env/agents -> ../agents (see docs/golden.md)")
    return root


def commit_of(root: Path) -> dict:
    def git(*args: str) -> str:
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              check=True).stdout.strip()

    try:
        head = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", "balance_env", "agents")
    except (OSError, subprocess.CalledProcessError):
        return {"commit": None, "dirty": None}
    return {"commit": head, "dirty": bool(dirty)}


def header(sets: list[str], command: str = "python scripts/make_golden.py --out tests/golden") -> dict:
    root = source_root()
    extra = {"controllers": list(ADDED_CONTROLLERS)} if sets == ["controllers_added"] else {}
    return {"format": FORMAT, **commit_of(root), "versions": versions(),
            "command": command, "sets": sets, **extra,
            "parameters": {"suite_seed": SUITE_SEED, "suite_episodes": SUITE_EPISODES,
                           "scenarios_per_suite": SCENARIOS_PER_SUITE, "env_seed": ENV_SEED,
                           "env_steps": ENV_STEPS, "env_action_scale": ENV_ACTION_SCALE}}


def write_set(out: Path, name: str, records: Iterator[dict]) -> tuple[int, float]:
    """Write ``<out>/<name>.jsonl``; returns (records, CPU seconds)."""
    t0 = time.process_time()
    lines = []
    for rec in records:
        line = dumps(rec)
        lines.append(line)
        print(f"  {name}: {line[:110]}", flush=True)
    tmp = out / f".{name}.jsonl.tmp"
    tmp.write_text("".join(line + "\n" for line in lines))
    tmp.replace(out / f"{name}.jsonl")
    return len(lines), time.process_time() - t0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="folder of the golden files (tests/golden)")
    parser.add_argument("--only", choices=SETS, action="append",
                        help="write only this record set (repeatable); leaves header.json alone "
                             "(a set with its own header, controllers_added, writes that)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    root = source_root()
    print(f"balance_env from {balance_env.__file__} ({commit_of(root)})", flush=True)
    sets = args.only or list(SETS)
    makers = {"controllers": controller_records, "envs": env_records, "agents": agent_records,
              "controllers_added": added_controller_records}
    # the provenance of the code the records come from, taken before any is made
    own = {name: header([name], f"python scripts/make_golden.py --out tests/golden --only {name}")
           for name in sets if name in OWN_HEADER_SETS}
    shared = header([s for s in sets if s not in OWN_HEADER_SETS]) if not args.only else None
    total = 0.0
    for name in sets:
        n, cpu = write_set(args.out, name, makers[name]())
        total += cpu
        print(f"{name}: {n} records, {cpu:.1f} s CPU", flush=True)
    for name, head in own.items():
        (args.out / header_name(name)).write_text(json.dumps(head, indent=1, sort_keys=True) + "\n")
    if shared is not None:
        (args.out / "header.json").write_text(json.dumps(shared, indent=1, sort_keys=True) + "\n")
    print(f"total {total:.1f} s CPU", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
