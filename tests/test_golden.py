"""Golden episodes (issue 20, item 13): the committed behaviour, compared field by field.

``tests/golden/`` holds, made by ``scripts/make_golden.py`` at the commit its
``header.json`` names: every named controller × every suite on a small scenario list
(``controllers.jsonl``), a seeded rollout of every registered id × action mode
(``envs.jsonl``) and the bundled agents' episodes (``agents.jsonl``); the controllers
named after that (``controllers_added.jsonl``, made at the commit of its own
``controllers_added.header.json``) on the same scenarios.  Each test here
recomputes a group of records with the code at hand (the script's own functions) and
compares them exactly: floats bit for bit (``float.hex``), the type of every value too.
A change of behaviour is then a decision (regenerate, with a CHANGELOG line:
docs/golden.md), never an accident.

Bit-identical results are promised on the same library versions only: every comparison
skips, saying why, where the versions differ from the header's; it fails on anything
else.  Controllers, suites, ids, action modes and agents added after the golden was made
are not compared (:func:`test_not_in_golden_is_listed` names them); those of the golden
that no longer exist fail.
"""

from __future__ import annotations

import functools
import importlib.util
import json
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = Path(__file__).resolve().parent / "golden"
SETS = ("controllers", "envs", "agents", "controllers_added")
#: The record sets of controller episodes (their records are compared alike).
CONTROLLER_SETS = ("controllers", "controllers_added")
STEP_FIELDS = ("obs_sha256", "reward", "terminated", "truncated")
MAX_REPORTED = 12

pytestmark = pytest.mark.slow


def _load_script():
    spec = importlib.util.spec_from_file_location("make_golden", ROOT / "scripts" / "make_golden.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


mg = _load_script()


def _read(name: str) -> list[dict]:
    path = GOLDEN / f"{name}.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []


@functools.cache
def golden(name: str) -> tuple[dict, ...]:
    return tuple(_read(name))


def _groups(name: str, key) -> list[str]:
    try:
        return sorted({key(r) for r in golden(name)})
    except (OSError, ValueError, KeyError):  # reported by test_golden_files
        return []


@functools.cache
def header_of(record_set: str) -> dict:
    """The header of a record set (``header.json``, or the set's own)."""
    path = GOLDEN / mg.header_name(record_set)
    assert path.is_file(), f"{path} is missing: python scripts/make_golden.py --out tests/golden (docs/golden.md)"
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def header() -> dict:
    return header_of("controllers")


def check_versions(record_set: str) -> None:
    """Skip (with the differences) unless this machine has the library versions of the
    set's header; fail if make_golden.py's parameters are not the header's."""
    head = header_of(record_set)
    now = mg.versions()
    diff = {k: (head["versions"].get(k), now.get(k)) for k in sorted(set(head["versions"]) | set(now))
            if head["versions"].get(k) != now.get(k)}
    if diff:
        pytest.skip(f"golden episodes ({mg.header_name(record_set)}) are bit-identical only on the library "
                    f"versions they were made with; "
                    + ", ".join(f"{k}: golden {a} != here {b}" for k, (a, b) in diff.items())
                    + " (regenerate: docs/golden.md)")
    params = head["parameters"]
    here = {"suite_seed": mg.SUITE_SEED, "suite_episodes": mg.SUITE_EPISODES,
            "scenarios_per_suite": mg.SCENARIOS_PER_SUITE, "env_seed": mg.ENV_SEED, "env_steps": mg.ENV_STEPS,
            "env_action_scale": mg.ENV_ACTION_SCALE}
    assert params == here, f"the golden was made with parameters {params}; make_golden.py now has {here}"


@pytest.fixture(scope="module")
def same_versions(header) -> None:
    """Skip (with the differences) unless this machine has the header's library versions."""
    check_versions("controllers")


# ---------------------------------------------------------------------- comparison
def _fmt(x) -> str:
    return f"{x!r} ({x.hex()})" if isinstance(x, float) else repr(x)


def differences(golden_value, current, path: str = "") -> list[str]:
    """Every difference of ``current`` from ``golden_value`` (both as read from JSON):
    ``"path: golden X != current Y"``; floats compared bit for bit, types too."""
    if type(golden_value) is not type(current):
        return [f"{path}: golden {_fmt(golden_value)} ({type(golden_value).__name__}) != current "
                f"{_fmt(current)} ({type(current).__name__})"]
    if isinstance(golden_value, dict):
        out = []
        for k in sorted(set(golden_value) | set(current)):
            sub = f"{path}.{k}" if path else k
            if k not in current:
                out.append(f"{sub}: in the golden ({_fmt(golden_value[k])}), missing now")
            elif k not in golden_value:
                out.append(f"{sub}: new field ({_fmt(current[k])}), not in the golden")
            else:
                out += differences(golden_value[k], current[k], sub)
        return out
    if isinstance(golden_value, list):
        if path.endswith("steps"):
            return _step_differences(golden_value, current, path)
        out = [f"{path}: golden has {len(golden_value)} items, current {len(current)}"] \
            if len(golden_value) != len(current) else []
        for k, (a, b) in enumerate(zip(golden_value, current)):
            out += differences(a, b, f"{path}[{k}]")
        return out
    if isinstance(golden_value, float):
        same = golden_value.hex() == current.hex()
    else:
        same = golden_value == current
    return [] if same else [f"{path}: golden {_fmt(golden_value)} != current {_fmt(current)}"]


def _step_differences(golden_steps: list, steps: list, path: str) -> list[str]:
    """An env rollout's steps: the first step that differs (each field) and how many do."""
    out = []
    if len(golden_steps) != len(steps):
        out.append(f"{path}: golden has {len(golden_steps)} steps, current {len(steps)}")
    bad = [k for k, (a, b) in enumerate(zip(golden_steps, steps)) if differences(a, b)]
    if bad:
        k = bad[0]
        for j, name in enumerate(STEP_FIELDS):
            out += differences(golden_steps[k][j], steps[k][j], f"{path}[{k}].{name}")
        out.append(f"{path}: {len(bad)} of {min(len(golden_steps), len(steps))} steps differ, "
                   f"the first at step {k + 1}")
    return out


def _report(where: str, diffs: list[str]) -> str:
    shown = diffs[:MAX_REPORTED]
    more = f"\n    ... and {len(diffs) - MAX_REPORTED} more" if len(diffs) > MAX_REPORTED else ""
    return f"{where}:\n    " + "\n    ".join(shown) + more


def _check_episode(file: str, rec: dict) -> list[str]:
    """Recompute one run_episode record; the report of its differences (empty: identical)."""
    from balance_env.benchmark.suites import SUITES, scenario_hash

    where = f"{file}: {rec['controller']} / {rec['suite']} / index {rec['index']}"
    if rec["suite"] not in SUITES:
        return [_report(where, [f"suite {rec['suite']!r} of the golden no longer exists"])]
    sc = mg.scenario_at(rec["suite"], rec["index"])
    if sc is None:
        return [_report(where, ["the suite has no such scenario any more"])]
    if scenario_hash([sc]) != rec["scenario_hash"]:
        return [_report(where, [f"scenario_hash: golden {rec['scenario_hash']} != current {scenario_hash([sc])} "
                                f"(the scenario itself changed)"])]
    diffs = differences(rec, mg.roundtrip(mg.episode_record(rec["controller"], rec["suite"], sc)))
    return [_report(where, diffs)] if diffs else []


def _fail(failures: list[str], what: str, n: int) -> None:
    if failures:
        pytest.fail(f"{len(failures)} of {n} golden {what} differ from the current code "
                    f"(a deliberate change: regenerate, docs/golden.md):\n" + "\n".join(failures), pytrace=False)


# ---------------------------------------------------------------------- tests
def test_golden_files():
    """The golden is complete, each set was made from a clean commit, and no record is
    there twice (a controller episode in both controller sets neither)."""
    for name in SETS:
        head = header_of(name)
        assert head.get("format") == mg.FORMAT
        assert head.get("commit") and head.get("dirty") is False, f"{mg.header_name(name)}: golden made from " \
            f"{head.get('commit')}, dirty={head.get('dirty')}: make it from a clean checkout"
    keys = {"controllers": lambda r: (r["controller"], r["suite"], r["index"]),
            "controllers_added": lambda r: (r["controller"], r["suite"], r["index"]),
            "envs": lambda r: (r["id"], r["action_mode"]),
            "agents": lambda r: (r["controller"], r["suite"], r["index"])}
    for name in SETS:
        records = golden(name)
        assert records, f"tests/golden/{name}.jsonl is missing or empty"
        seen = [keys[name](r) for r in records]
        assert len(seen) == len(set(seen)), f"{name}.jsonl has duplicate records"
    both = {r["controller"] for r in golden("controllers")} & {r["controller"] for r in golden("controllers_added")}
    assert not both, f"controllers in both controllers.jsonl and controllers_added.jsonl: {sorted(both)}"
    assert sorted({r["controller"] for r in golden("controllers_added")}) == sorted(
        header_of("controllers_added").get("controllers", ())), "controllers_added.jsonl: not its header's controllers"


def _controller_set(controller: str) -> str:
    """The record set that holds ``controller``'s episodes."""
    return next((s for s in CONTROLLER_SETS if any(r["controller"] == controller for r in golden(s))),
                CONTROLLER_SETS[0])


@pytest.mark.parametrize("controller", sorted({c for s in CONTROLLER_SETS
                                               for c in _groups(s, lambda r: r["controller"])}))
def test_controller_episodes(controller):
    """Every golden episode of one named controller, on every suite, is bit-identical
    (``controllers.jsonl`` or, for one named after it, ``controllers_added.jsonl``)."""
    from balance_env.controllers import CONTROLLERS

    record_set = _controller_set(controller)
    check_versions(record_set)
    file = f"{record_set}.jsonl"
    assert controller in CONTROLLERS, (f"controller {controller!r} is in tests/golden/{file} but no "
                                       f"longer in CONTROLLERS (removed or renamed: regenerate, docs/golden.md)")
    records = [r for r in golden(record_set) if r["controller"] == controller]
    failures = [f for rec in records for f in _check_episode(file, rec)]
    _fail(failures, f"episodes of {controller}", len(records))


@pytest.mark.parametrize("env_id", _groups("envs", lambda r: r["id"]))
def test_env_rollouts(env_id, same_versions):
    """The seeded rollout of one registered id in every action mode is bit-identical (a
    mode the env refused still refuses, with the same error)."""
    from balance_env.env import ACTION_MODES

    assert env_id in mg.registered_ids(), f"{env_id} is in tests/golden/envs.jsonl but no longer registered"
    records = [r for r in golden("envs") if r["id"] == env_id]
    failures = []
    for rec in records:
        where = f"envs.jsonl: {env_id} / action_mode={rec['action_mode']}"
        if rec["action_mode"] not in ACTION_MODES:
            failures.append(_report(where, ["the action mode no longer exists"]))
            continue
        diffs = differences(rec, mg.roundtrip(mg.env_record(env_id, rec["action_mode"])))
        if diffs:
            failures.append(_report(where, diffs))
    _fail(failures, f"rollouts of {env_id}", len(records))


@pytest.mark.parametrize("case", _groups("agents", lambda r: f"{r['controller']}@{r['suite']}"))
def test_agent_episodes(case, same_versions):
    """Each bundled agent's golden episode (and the runner's ``joint_residual``) is
    bit-identical."""
    controller, _, suite = case.partition("@")
    if controller != "joint_residual":
        from balance_env.agents import bundled_agents

        name = controller.partition(":")[2]
        assert name in bundled_agents(), f"agent {controller!r} is in tests/golden/agents.jsonl but no longer bundled"
    records = [r for r in golden("agents") if r["controller"] == controller and r["suite"] == suite]
    failures = [f for rec in records for f in _check_episode("agents.jsonl", rec)]
    _fail(failures, f"episodes of {controller}", len(records))


def test_not_in_golden_is_listed():
    """What the code has and the golden lacks (added since it was made) is not compared:
    named here, as a warning; the golden's own that is gone fails in the tests above."""
    from balance_env.benchmark.suites import SUITES
    from balance_env.controllers import CONTROLLERS
    from balance_env.env import ACTION_MODES

    covered = {r["controller"] for s in CONTROLLER_SETS for r in golden(s)}
    new = {
        "controllers": sorted(set(CONTROLLERS) - covered),
        "suites": sorted(set(SUITES) - {r["suite"] for r in golden("controllers")}),
        "ids": sorted(set(mg.registered_ids()) - {r["id"] for r in golden("envs")}),
        "action modes": sorted(set(ACTION_MODES) - {r["action_mode"] for r in golden("envs")}),
        "agents": sorted({c for c, _ in mg.agent_cases()} - {r["controller"] for r in golden("agents")}),
    }
    new = {k: v for k, v in new.items() if v}
    if new:
        warnings.warn("not in the golden episodes (added after tests/golden was made; not compared): "
                      + "; ".join(f"{k}: {', '.join(v)}" for k, v in new.items()), stacklevel=1)


def test_differences_name_field_and_values():
    """The comparison itself: bit-for-bit floats (-0.0 vs 0.0, NaN strings), types, missing
    and new fields, steps."""
    assert differences({"a": 0.1, "b": [1, 2]}, {"a": 0.1, "b": [1, 2]}) == []
    (d,) = differences({"result": {"x": 0.0}}, {"result": {"x": -0.0}})
    assert d.startswith("result.x: golden 0.0") and "-0.0" in d
    (d,) = differences({"x": 1}, {"x": 1.0})
    assert "int" in d and "float" in d
    assert differences({"x": None}, {"x": None}) == [] and len(differences({"x": None}, {"x": 0.5})) == 1
    assert "missing now" in differences({"x": 1}, {})[0] and "new field" in differences({}, {"x": 1})[0]
    g = [["a", 1.0, False, False], ["b", 2.0, False, False]]
    c = [["a", 1.0, False, False], ["b", 2.5, True, False]]
    d = differences({"steps": g}, {"steps": c})
    assert any("steps[1].reward: golden 2.0" in x for x in d) and any("steps[1].terminated" in x for x in d)
    assert any("1 of 2 steps differ, the first at step 2" in x for x in d)
