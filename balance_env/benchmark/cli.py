"""Fall rates and push-recovery envelopes of every controller on identical, seeded
push benchmarks (``balance-evaluate``, ``python evaluate.py``).

Each suite is a deterministic scenario list made from ``--seed`` (see
``balance_env.benchmark``); every controller runs on that same list, and its SHA-256 is
stored with the results.  For each suite, under ``--out/<suite>/``:

  manifest.json    the suite, seed, scenario list and its hash, the code's hash, the
                   versions of python, mujoco, numpy, numba, torch and SB3, the
                   environment's dynamics version and ids (``balance_env.ENV_VERSION``)
  episodes.jsonl   one line per (controller, scenario): fallen, time of fall, max COG
                   error, min ZMP margin, peak joint torque, and a digest of the line
                   (a line changed afterwards is refused by --resume); appended and
                   fsync'ed line by line: an interrupted run loses nothing already written
  summary.json     fall rate per controller and level with a 95 % Wilson interval,
                   critical level (fall-rate grid crossing 50 %), every controller's
                   paired Δ against the reference (bootstrap interval, McNemar p),
                   written atomically
  summary.md       the Markdown table that is also printed
  fall_rate.png / envelope.png
and, for more than one suite, ``--out/comparison.md``: suites × controllers, each cell
the fall rate, the paired Δ against the reference and McNemar's p (also printed).

``--suite-seeds 100,101,102`` (or ``development`` = 0,1,2,3,4, ``reporting`` =
100,101,102: ``balance_env.benchmark.suites.DEVELOPMENT_DRAWS`` / ``REPORTING_DRAWS``;
not with ``--seed``) runs every suite on several scenario draws, one per suite seed
(docs/draws.md).  Each draw is a complete results folder as above,
``--out/<suite>/seed-<S>/`` (resumable draw by draw with ``--resume``), and the draws
are pooled per suite into
  pooled.json      per controller the fall rate of every draw and pooled (Wilson
                   interval), and its paired comparison with the reference per draw and
                   pooled: Δ = (Σb − Σc)/Σn with a hierarchical bootstrap interval
                   (``ci95``: draws, then scenarios within levels, then agent seeds) and
                   the exact stratified McNemar p; a draw with missing episodes is
                   listed as incomplete and left out of the pooled figures
  pooled.md        its table (also printed)
and, for more than one suite, ``--out/pooled.md``: suites × controllers, pooled.

With no arguments (``make evaluate``): the standard comparison, every discriminating
suite (``balance_env.benchmark.suites``: model error with and without pushes, standing
and walking, oracle and estimated sensing; soft servos; sustained pushes; a tilting
floor), 40 scenarios each, of open_loop, cog_jacobian, cog_jacobian_robust and
cog_jacobian_damped, with a bundled agent in the two push suites
(ppo:stand_residual_ppo, ppo:walk_residual_ppo_600k); every controller
is compared paired with the reference (``--reference``, default cog_jacobian): Δ fall
rate with a bootstrap interval and McNemar's exact p.  ``--resume`` continues a folder
of the same scenario list, code, library versions and environment version (a torn
last line is discarded; any other bad line is an error).  Ctrl-C (SIGINT, also when
started in the background) stops the run; the episodes written so far are kept.
Every folder a run writes is locked while it runs (``<folder>/.lock``, ``fcntl.flock``,
removed at the end): a second ``evaluate`` on the same folder is refused at once (exit
status 2, naming the first one's pid) and writes nothing; a lock left by a killed run
does not block.

Every agent named (``ALGO:NAME``, ``ALGO:PATH``) is loaded once before anything is written
and checked against the env of its episodes (:func:`check_agents`): a ``sac:`` name for a
PPO model, a damaged model zip, an action or observation size that env does not give are
errors then (exit status 2), not a worker's traceback after the reference's episodes.  A
model saved without this project's ``config.yml`` (a plain SB3 model) is scored in the
registered observation layout its observation size names (the ``-v2`` ids' 82 values, the
69 of ``-v0``/``-v1``), said in a note; ``--agent-env-id ID`` names it instead.  Warnings
an agent raises while it loads or acts are printed once per agent and run.  A write the
system refuses (the disk full) is one error naming the file; the episodes written before
it are kept, and nothing half-written is counted by ``--resume``.

Examples:
  python evaluate.py
  python evaluate.py --suite envelope --controllers open_loop,cog_jacobian --workers 2
  python evaluate.py --suite stand-levels --episodes 20 --resume
  python evaluate.py --add-controllers \\
      cog_jacobian_guarded,cog_jacobian_zrel,cog_jacobian_soft,cog_jacobian_zmp,cog_jacobian_filtered,bundled
  python evaluate.py --suite walk-model-error,walk-model-error-oracle --episodes 200 --reference open_loop
  python evaluate.py --controllers cog_jacobian,ppo:stand_residual_ppo
  python evaluate.py --suite walk-soft-servo --suite-seeds reporting \\
      --controllers open_loop,cog_jacobian,cog_jacobian_robust --reference open_loop --out results/reporting
  python evaluate.py --controllers ppo:zoo_run/best_model.zip --agent-action-mode residual \\
      --agent-env-kwargs '{"observation_extras": "all"}'
  python evaluate.py --controllers cog_jacobian,ppo:my_model.zip --agent-action-mode residual
  python evaluate.py --robot strider --suite stand-levels --controllers open_loop,cog_jacobian

``--robot NAME`` runs the suites on another robot (``balance_env.robot.robot_names``; default
hoap1): its scenarios are drawn for that robot and name it, and so does the manifest.  Suites,
controllers and robots registered in Python (``balance_env.benchmark.suites.register_suite``,
``balance_env.controllers.register_controller``, ``balance_env.robot.register_robot``;
docs/extending.md) are taken by name when :func:`main` is called from that process.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import json
import math
import multiprocessing as mp
import os
import signal
import sys
import time
import warnings
from collections.abc import Iterable, Iterator
from pathlib import Path

import gymnasium as gym

from ..actions import action_mode_names, make_action_mode
from ..constants import TICK
from ..env import ACTION_MODES, ENV_VERSION, BalanceEnv
from ..errors import BalanceEnvError, BalanceEnvValueError, did_you_mean
from ..fileio import DISK_FULL, BalanceEnvWriteError, atomic_write, folder_lock, write_error
from ..plots import plot_envelope, plot_fall_rates
from ..policies import load_policy
from ..robot import DEFAULT_ROBOT, get_robot, robot_name, robot_names
from .report import comparison_table, pooled_comparison_table, pooled_report, report
from .runner import (
    CHECK_PERIOD,
    agent_fingerprint,
    bundled_controllers,
    check_controller,
    controller_names,
    envelope_search,
    is_agent,
    run_episode,
)
from .stats import DEFAULT_REFERENCE, summarize, summarize_draws
from .store import ResultsFolder, make_manifest, read_records
from .suites import (
    BUILTIN_SUITES,
    DISCRIMINATING_SUITES,
    DRAW_SPLITS,
    STEP_SUITE_CONTROLLERS,
    STEPPING_SUITES,
    Scenario,
    get_suite,
    make_suite,
    scenario_hash,
)

__all__ = [
    "DEFAULT_SUITES", "DEFAULT_ANALYTIC", "AGENT_SUITES", "DEFAULT_AGENTS", "DEFAULT_EPISODES", "default_episodes",
    "default_controllers", "main", "build_parser", "run_suites", "run_draws", "parse_suite_seeds", "draw_folder",
    "prog_name", "check_agents",
]

DEFAULT_SUITES = ",".join(DISCRIMINATING_SUITES)
#: The analytic controllers of the standard comparison: open loop, the pure method, ``cog_jacobian_robust``
#: (the fixes of docs/diagnosis.md §1–5, which the bundled -v2 agents are trained on) and
#: ``cog_jacobian_damped`` (robust plus §6's two fixes and §7's servo damping, the reporting
#: draws' best); the other variants (``cog_jacobian_compliant``, ...) by ``--controllers``.
#: The ``--add-controllers`` token for "every bundled agent of the suite's pattern".
BUNDLED = "bundled"
DEFAULT_ANALYTIC = ("open_loop", "cog_jacobian", "cog_jacobian_robust", "cog_jacobian_damped")
#: Suites where a bundled agent runs by default (push recovery, what they were trained for), and which:
#: an agent episode costs 5–10 analytic ones, so the rest are left to ``--controllers``.
AGENT_SUITES = ("stand-model-push", "walk-model-push")
DEFAULT_AGENTS = {"stand": "ppo:stand_residual_ppo", "walk": "ppo:walk_residual_ppo_600k"}
#: Episodes of the built-in suites without ``--episodes`` (each :class:`~balance_env.benchmark.suites.Suite`'s
#: ``default_episodes``): per level in a level suite, in all otherwise; 40 scenarios a discriminating suite (a
#: fall-rate difference of 0.2 whose discordant scenarios go one way is significant, McNemar p < 0.05, with
#: probability 0.84 and p < 0.01 with probability 0.56; 0.3 with 0.99 / 0.94), 4 a level in the others.
DEFAULT_EPISODES = {name: su.default_episodes for name, su in BUILTIN_SUITES.items()}


def default_episodes(suite: str) -> int:
    """The episodes a suite runs without ``--episodes`` (its ``Suite.default_episodes``)."""
    return get_suite(suite).default_episodes


def default_controllers(suite: str, robot: str | None = None) -> list[str]:
    """The controllers a suite runs without ``--controllers``: :data:`DEFAULT_ANALYTIC`,
    plus the pattern's agent of :data:`DEFAULT_AGENTS` in :data:`AGENT_SUITES` (if
    bundled), and every bundled agent of the pattern in the suites outside
    :data:`~balance_env.benchmark.suites.DISCRIMINATING_SUITES` (stand-levels, walk-levels, ...).
    On a robot other than the default (``robot``), no agent: the bundled ones act on HOAP-1."""
    if suite in STEPPING_SUITES:
        return list(STEP_SUITE_CONTROLLERS)
    out = list(DEFAULT_ANALYTIC)
    if robot is not None and robot_name(robot) != DEFAULT_ROBOT:
        return out if get_suite(suite).discriminating else out[:2]
    if not get_suite(suite).discriminating:
        return out[:2] + bundled_controllers(suite)
    if suite in AGENT_SUITES:
        agent = DEFAULT_AGENTS["stand" if suite.startswith("stand") else "walk"]
        out += [agent] if agent in bundled_controllers(suite) else []
    return out


def _task(args):
    """One episode (or envelope search); returns (controller, index, result, warnings):
    the warnings it raised as (category, message) pairs, each once, for the parent to
    print once per controller (:class:`_Warnings`), not once per episode and worker."""
    controller, scenario_dict, envelope, agent_options = args
    sc = Scenario.from_dict(scenario_dict)
    with warnings.catch_warnings(record=True) as caught:
        res = (envelope_search(controller, sc, **agent_options) if envelope
               else run_episode(controller, sc, **agent_options))
    return controller, scenario_dict["index"], res, list(dict.fromkeys(_warning_key(w) for w in caught))


def _warning_key(w: warnings.WarningMessage) -> tuple[str, str]:
    return w.category.__name__, str(w.message)


class _Warnings:
    """The warnings of a run, printed once per controller (``prog: warning: NAME: ...``,
    on stderr, above the progress bar): at load time in this process and from the
    episodes' workers."""

    def __init__(self):
        self.seen: set[tuple[str, str, str]] = set()

    def emit(self, controller: str, caught: Iterable[tuple[str, str]], bar=None) -> None:
        for category, message in caught:
            if (controller, category, message) in self.seen:
                continue
            self.seen.add((controller, category, message))
            kind = "" if category == "UserWarning" else f"{category}: "
            line = f"{prog_name()}: warning: {controller}: {kind}{message}"
            if bar is not None:
                bar.write(line, file=sys.stderr)
            else:
                print(line, file=sys.stderr, flush=True)


def _init_worker() -> None:
    """A pool worker: Ctrl-C is left to the main process (which then stops the pool), and
    torch, where this process already has it (the agents were loaded here before the
    fork, :func:`check_agents`), computes on one thread, as a worker that imports it
    itself does (``OMP_NUM_THREADS=1``): the OpenMP thread team a forked child inherits
    from a parent that used several threads does not exist in the child, and its first
    parallel region would wait for it forever."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    torch = sys.modules.get("torch")
    if torch is not None:
        with contextlib.suppress(Exception):
            torch.set_num_threads(1)


def _map(tasks: list, workers: int, backend: str) -> Iterator:
    """Results in task order, as they become available."""
    if backend == "ray":
        import ray

        if not ray.is_initialized():
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        remote = ray.remote(_task)
        refs = [remote.remote(t) for t in tasks]
        for ref in refs:
            yield ray.get(ref)
        return
    if workers <= 1:
        for t in tasks:
            yield _task(t)
        return
    # fork where the platform has it: workers start in milliseconds instead of re-importing
    ctx = mp.get_context("fork" if "fork" in mp.get_all_start_methods() else "spawn")
    with ctx.Pool(workers, initializer=_init_worker) as pool:
        yield from pool.imap(_task, tasks, chunksize=1)


def _progress(total: int, initial: int, desc: str, enabled: bool):
    if enabled and importlib.util.find_spec("tqdm") is not None:
        from tqdm import tqdm

        return tqdm(total=total, initial=initial, desc=desc, unit="ep", file=sys.stderr)
    return None


def _split(text: str, what: str) -> list[str]:
    items = [x.strip() for x in text.split(",")]
    if not any(items):
        raise BalanceEnvValueError(f"--{what} is empty; give a comma-separated list")
    if not all(items):
        raise BalanceEnvValueError(f"--{what} {text!r} has an empty item")
    dup = sorted({x for x in items if items.count(x) > 1})
    if dup:
        raise BalanceEnvValueError(f"--{what} names {', '.join(dup)} more than once: every episode would be run and "
                                   "counted twice")
    return items


_SCENARIO_KEYS = ("pattern", "pushes", "control_period", "episode_duration", "world")


def _agent_options(action_mode: str | None, env_kwargs_json: str | None, env_id: str | None = None) -> dict:
    """``--agent-action-mode``, ``--agent-env-kwargs`` and ``--agent-env-id`` checked:
    ``{"action_mode", "env_kwargs"}`` and ``"env_id"`` where one is given."""
    modes = action_mode_names()
    if action_mode is not None and action_mode not in modes:
        raise BalanceEnvValueError(f"--agent-action-mode {action_mode!r}; allowed: {', '.join(modes)}"
                                   f"{did_you_mean(action_mode, modes)}")
    env_kwargs = None
    if env_kwargs_json is not None:
        try:
            env_kwargs = json.loads(env_kwargs_json)
        except json.JSONDecodeError as exc:
            raise BalanceEnvValueError(f"--agent-env-kwargs is not JSON ({exc.msg}): {env_kwargs_json!r}") from exc
        if not isinstance(env_kwargs, dict):
            raise BalanceEnvValueError(f"--agent-env-kwargs must be a JSON object of BalanceEnv arguments, got "
                                       f"{env_kwargs_json!r}")
        period = CHECK_PERIOD * TICK
        # the scenario sets these for every episode; a value given here would be overwritten silently
        # (a control_period equal to the benchmark's is a no-op and stays accepted)
        clash = [k for k in _SCENARIO_KEYS if k in env_kwargs
                 and not (k == "control_period" and isinstance(env_kwargs[k], (int, float))
                          and not isinstance(env_kwargs[k], bool) and abs(env_kwargs[k] - period) <= 1e-12)]
        if clash:
            raise BalanceEnvValueError(
                f"--agent-env-kwargs sets {', '.join(clash)}, which the benchmark scenario sets for every "
                f"episode (pattern, pushes, episode_duration and world come from the suite's scenarios, "
                f"control_period is the benchmark's {period:g} s): the value would be ignored; leave "
                f"{'it' if len(clash) == 1 else 'them'} out")
        if "robot" in env_kwargs:
            raise BalanceEnvValueError("--agent-env-kwargs sets robot: the robot is the suite's, give it with "
                                       "--robot")
    out = {"action_mode": action_mode, "env_kwargs": env_kwargs}
    if env_id is not None:
        ids = list(_balance_ids())
        if env_id not in ids:
            raise BalanceEnvValueError(f"--agent-env-id {env_id!r} is not a registered id of this environment; "
                                       f"allowed: {', '.join(ids)}{did_you_mean(env_id, ids)}")
        out["env_id"] = env_id
    return out


# ---------------------------------------------------------------- the agents, checked before anything is written
def _balance_ids() -> dict[str, dict]:
    """Every registered id of :class:`~balance_env.env.BalanceEnv` with its kwargs, in
    registration order."""
    return {env_id: dict(spec.kwargs or {}) for env_id, spec in gym.registry.items()
            if spec.entry_point in ("balance_env.env:BalanceEnv", BalanceEnv)}


def _layout(kwargs: dict) -> dict:
    """A registered id's kwargs less those the benchmark's scenario sets (and the robot):
    what it adds to an agent's env, its observation layout (``observation_extras``)."""
    return {k: v for k, v in kwargs.items() if k not in _SCENARIO_KEYS and k != "robot"}


def _episode_kwargs(name: str, env_id: str | None, env_kwargs: dict | None, action_mode: str | None,
                    robot) -> dict:
    """The :class:`~balance_env.env.BalanceEnv` arguments of an agent's benchmark episodes
    (less the scenario's pattern and episode duration), as the runner assembles them
    (``runner._run_env``): the id's registered kwargs, the agent's env kwargs over them,
    its action mode, the benchmark's control period, no pushes and no world of its own.
    An agent trained on another robot or at another control period is refused, as there."""
    registered = dict(gym.spec(env_id).kwargs) if env_id in gym.registry else {}
    kw = {**registered, **(env_kwargs or {})}
    trained_on = kw.pop("robot", None)
    if trained_on is not None and robot_name(trained_on) != robot_name(robot):
        raise BalanceEnvValueError(f"agent {name!r} acts on robot {robot_name(trained_on)!r}; the scenario is "
                                   f"for robot {robot_name(robot)!r}")
    period = kw.get("control_period", CHECK_PERIOD * TICK)
    if isinstance(period, bool) or not isinstance(period, (int, float)) or abs(period - CHECK_PERIOD * TICK) > 1e-12:
        raise BalanceEnvValueError(f"agent {name!r} was trained with control_period {period} s; the benchmark "
                                   f"runs agents at {CHECK_PERIOD * TICK} s")
    kw.pop("episode_duration", None)
    kw.pop("pattern", None)  # the scenario's
    kw.update(action_mode=action_mode, pushes=None, control_period=CHECK_PERIOD * TICK, world=None)
    return kw


def _env_shapes(name: str, kw: dict, robot, pattern: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(observation shape, action shape) of ``BalanceEnv(robot=robot, pattern=pattern, **kw)``."""
    try:
        env = BalanceEnv(robot=get_robot(robot), pattern=pattern, **kw)
    except Exception as exc:  # noqa: BLE001  (any failure here is the agent's env's: said before any episode)
        shown = {k: v for k, v in kw.items() if k not in ("pushes", "world", "control_period")}
        raise BalanceEnvValueError(f"controller {name!r}: its episodes' env (BalanceEnv on {pattern} with "
                                   f"{shown}) cannot be built: {type(exc).__name__}: {exc}") from exc
    try:
        return tuple(env.observation_space.shape), tuple(env.action_space.shape)
    finally:
        env.close()


def _kwargs_text(kw: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in kw.items()) or "no extras"


def _known_layouts(name: str, user_kwargs: dict, action_mode: str | None, robot, pattern: str) -> list[tuple]:
    """The observation layouts of the registered ids (each distinct layout once, the
    current ids' first, BalanceEnv's own defaults among them): (ids, layout kwargs,
    observation shape, action shape) with the user's env kwargs over each."""
    groups: dict[str, tuple[dict, list[str]]] = {}
    for env_id, kwargs in _balance_ids().items():
        with contextlib.suppress(BalanceEnvError):
            if "robot" in kwargs and robot_name(kwargs["robot"]) != robot_name(robot):
                continue  # another robot's id
        layout = _layout(kwargs)
        groups.setdefault(json.dumps(layout, sort_keys=True, default=repr), (layout, []))[1].append(env_id)
    groups.setdefault(json.dumps({}), ({}, []))  # BalanceEnv's defaults (the -v0/-v1 ids' layout)
    from_current = [g for g in groups.values() if any(i.endswith(f"-v{ENV_VERSION}") for i in g[1])]
    ordered = from_current + [g for g in groups.values() if g not in from_current]
    out = []
    for layout, ids in ordered:
        kw = _episode_kwargs(name, None, {**layout, **(user_kwargs or {})}, action_mode, robot)
        out.append((ids, layout, *_env_shapes(name, kw, robot, pattern)))
    return out


def _layouts_text(layouts: list[tuple], action_mode: str | None) -> str:
    parts = []
    for ids, layout, obs, _ in layouts:
        who = ", ".join(ids) if ids else "BalanceEnv's defaults"
        parts.append(f"{int(math.prod(obs))} ({who}: {_kwargs_text(layout)})")
    return f"the known observation layouts, with action mode {action_mode!r}, give " + "; ".join(parts)


def _modes_with(n_actions: int, robot) -> list[str]:
    n_joints = get_robot(robot).n_joints
    out = []
    for m in action_mode_names():
        with contextlib.suppress(Exception):  # a registered mode that cannot be made here is no candidate
            if make_action_mode(m, n_joints).size() == n_actions:
                out.append(m)
    return out


def _loader_options(agent_options: dict) -> dict:
    """What an agent is loaded with (``action_mode``, ``env_kwargs``: those given; with
    ``--agent-env-id``, that id's layout under the given env kwargs)."""
    opts = {k: agent_options[k] for k in ("action_mode", "env_kwargs") if agent_options.get(k) is not None}
    if agent_options.get("env_id") is not None:
        opts["env_kwargs"] = {**_layout(gym.spec(agent_options["env_id"]).kwargs or {}),
                              **(agent_options.get("env_kwargs") or {})}
    return opts


def _agent_run(name: str, policy, agent_options: dict, robot, patterns: list[str], notes: list[str]) -> dict:
    """The options the workers load agent ``name`` with (``action_mode``, ``env_kwargs``:
    :func:`_loader_options`, or, for a model that records no env, the env kwargs of the
    registered layout its observation size names), after checking the loaded ``policy``
    against the env of its episodes: robot, control period, action and observation sizes."""
    user_kwargs, given_id = agent_options.get("env_kwargs"), agent_options.get("env_id")
    own_id = getattr(policy, "env_id", None)
    if given_id is not None and own_id is not None and own_id != given_id:
        raise BalanceEnvValueError(f"--agent-env-id {given_id!r} conflicts with controller {name!r}'s own env id "
                                   f"{own_id!r} (its config.yml): leave --agent-env-id out")
    run = _loader_options(agent_options)
    obs_space, act_space = getattr(policy, "observation_space", None), getattr(policy, "action_space", None)
    the_mode = getattr(policy, "action_mode", None) or agent_options.get("action_mode")
    env_kwargs = dict(getattr(policy, "env_kwargs", None) or {})
    for pattern in patterns:
        kw = _episode_kwargs(name, own_id, env_kwargs, the_mode, robot)
        obs, act = _env_shapes(name, kw, robot, pattern)
        if act_space is not None and tuple(act_space.shape) != act:
            n = int(math.prod(act_space.shape))
            fit = _modes_with(n, robot)
            raise BalanceEnvValueError(
                f"controller {name!r} acts with {n} numbers, but action mode {the_mode!r} takes "
                f"{int(math.prod(act))} on robot {robot_name(robot)!r}; the modes of {n} actions: "
                f"{', '.join(fit) or 'none'} (--agent-action-mode, for a model saved without its config.yml)")
        if obs_space is None or tuple(obs_space.shape) == obs:
            continue
        n = int(math.prod(obs_space.shape))
        layouts = _known_layouts(name, user_kwargs, the_mode, robot, pattern)
        where = (f"its env {own_id!r}" if own_id is not None else
                 f"--agent-env-id {given_id!r}" if given_id is not None else "its env")
        if own_id is None and given_id is None:  # a model saved without its env: its observation size names it
            fits = [(ids, layout) for ids, layout, o, a in layouts if o == tuple(obs_space.shape) and a == act]
            if fits:
                ids, layout = fits[0]
                run["env_kwargs"] = env_kwargs = {**layout, **(user_kwargs or {})}
                notes.append(f"{name}: the model records no env (no config.yml): its {n} observations are the "
                             f"layout of {', '.join(ids) or 'BalanceEnv'} ({_kwargs_text(layout)}), so it is "
                             f"scored with env kwargs {json.dumps(env_kwargs, default=repr)}")
                continue
        shown = {k: v for k, v in kw.items() if k not in ("pushes", "world", "control_period")}
        raise BalanceEnvValueError(
            f"controller {name!r} takes observations of {n} numbers, but {where} (BalanceEnv with "
            f"{_kwargs_text(shown)}) gives {int(math.prod(obs))}; {_layouts_text(layouts, the_mode)}: give the "
            "model's env with --agent-env-id or its observation_extras with --agent-env-kwargs")
    return run


def check_agents(controllers: dict[str, list[str]], agent_options: dict | None = None,
                 robot: str | None = None) -> tuple[dict[str, dict], _Warnings]:
    """Load every agent of ``controllers`` (suite -> names) once, here, before anything
    is written, and check it against the env of its episodes (robot, control period,
    action and observation sizes, the layout of a model saved without its env:
    :func:`_agent_run`).  The warnings raised meanwhile (the loader's, the env's) are
    printed once per agent.  Returns (agent -> the options its workers load it with,
    the run's :class:`_Warnings`).  Any failure is a
    :class:`~balance_env.errors.BalanceEnvError` naming the agent."""
    agent_options = agent_options or {"action_mode": None, "env_kwargs": None}
    said = _Warnings()
    runs: dict[str, dict] = {}
    notes: list[str] = []
    for name in dict.fromkeys(c for cs in controllers.values() for c in cs):
        if not is_agent(name):
            continue
        patterns = sorted({p for su, cs in controllers.items() if name in cs
                           for p in ((get_suite(su).pattern,) if get_suite(su).pattern else ("stand", "walk"))})
        with warnings.catch_warnings(record=True) as caught:
            try:
                policy = load_policy(name, **_loader_options(agent_options))
            except BalanceEnvError:
                raise
            except Exception as exc:  # noqa: BLE001  (a loader's own failure: said now, not in a worker)
                raise BalanceEnvValueError(f"controller {name!r} cannot be loaded: {type(exc).__name__}: "
                                           f"{exc}") from exc
            runs[name] = _agent_run(name, policy, agent_options, robot, patterns, notes)
        said.emit(name, dict.fromkeys(_warning_key(w) for w in caught))
    for note in notes:
        print(f"{prog_name()}: note: {note}", file=sys.stderr, flush=True)
    return runs, said


def _run_one(folder: ResultsFolder, suite: str, controllers: list[str], seed: int, episodes: int, workers: int,
             backend: str, plots: bool, progress: bool, agent_options: dict,
             reference: str | None = DEFAULT_REFERENCE, agent_runs: dict[str, dict] | None = None,
             said: _Warnings | None = None) -> dict:
    """Run a suite's missing episodes into ``folder``; ``agent_runs``: agent -> the options
    its episodes load it with (:func:`check_agents`; None: ``agent_options``' own)."""
    scenarios, h = folder.scenarios, folder.manifest["scenario_hash"]
    done = list(folder.records)
    have = {(r["controller"], r["index"]) for r in done}
    envelope = suite == "envelope"
    if agent_runs is None:
        agent_runs = {c: _loader_options(agent_options) for c in controllers if is_agent(c)}
    said = said if said is not None else _Warnings()
    tasks = [(c, s.as_dict(), envelope, agent_runs.get(c, {}) if is_agent(c) else {})
             for c in controllers for s in scenarios if (c, s.index) not in have]
    by_index = {s.index: s for s in scenarios}
    t0 = time.perf_counter()
    n_have = sum(1 for c, _ in have if c in controllers)
    bar = _progress(len(tasks) + n_have, n_have, suite, progress)
    with folder.append() as f:
        for controller, index, res, caught in _map(tasks, workers, backend):
            said.emit(controller, caught, bar)
            sc = by_index[index]
            rec = {"scenario_hash": h, "suite": suite, "controller": controller, "index": index,
                   "level": sc.level, "pattern": sc.pattern, "pushes": list(sc.pushes), **res}
            folder.write_record(f, rec)
            done.append(rec)
            if bar is not None:
                bar.update(1)
    if bar is not None:
        bar.close()
    summary = summarize([r for r in done if r["controller"] in controllers], h, reference)
    summary["controllers"] = {c: summary["controllers"][c] for c in controllers if c in summary["controllers"]}
    summary.update(suite=suite, seed=seed, episodes=episodes, wall_s=time.perf_counter() - t0)
    text = report(summary, suite, seed, h, folder.folder, plots)
    atomic_write(folder.folder / "summary.json", json.dumps(summary, indent=1))
    atomic_write(folder.folder / "summary.md", text)
    if plots:
        png = folder.folder / ("envelope.png" if envelope else "fall_rate.png")
        try:
            (plot_envelope if envelope else plot_fall_rates)(summary, png)
        except OSError as exc:
            raise write_error(png, exc, "a plot") from exc
    print(f"\n{text}", flush=True)
    return summary


def _open_folder(path: Path, suite: str, seed: int, episodes: int, controllers: list[str], agent_options: dict,
                 resume: bool, locks: contextlib.ExitStack, robot: str | None = None) -> ResultsFolder:
    """The results folder of one suite and scenario seed, locked (its lock held by
    ``locks``) and checked (nothing written yet but the lock file)."""
    scenarios = make_suite(suite, episodes, seed, robot)
    agents = {c: agent_fingerprint(c) for c in controllers if is_agent(c)}
    manifest = make_manifest(suite, seed, episodes, scenarios, scenario_hash(scenarios), agent_options, agents,
                             robot=robot_name(robot))
    folder = ResultsFolder(path, manifest, scenarios)
    locks.enter_context(folder.lock())
    folder.open(resume)
    return folder


def _lock(locks: contextlib.ExitStack, folder: Path) -> None:
    """Hold the lock of a folder the run writes files into besides the results folders."""
    locks.enter_context(folder_lock(folder, "results", hint="or use another --out"))


def run_suites(suites: Iterable[str], controllers: dict[str, list[str]], episodes: int | dict[str, int], seed: int,
               out: Path,
               workers: int = 1, resume: bool = False, backend: str = "process", plots: bool = False,
               progress: bool = False, agent_options: dict | None = None,
               reference: str | None = DEFAULT_REFERENCE, robot: str | None = None) -> dict[str, dict]:
    """Run every suite with its controllers; every folder is locked and checked before
    anything runs.

    ``controllers`` maps each suite to its controller list, ``episodes`` is one count
    or one per suite; every other controller is compared paired with ``reference``
    where it runs too.  Every ``out/<suite>/`` (and ``out`` itself for more than one
    suite: its ``comparison.md``) is locked for the whole run
    (:meth:`~balance_env.benchmark.store.ResultsFolder.lock`): a folder another process
    is writing is a :class:`~balance_env.errors.BalanceEnvLockedError` naming its pid,
    raised before anything is written.  ``robot``: a robot's name (default: the
    default robot; its scenarios name it).  Returns the summaries."""
    agent_options = agent_options or {"action_mode": None, "env_kwargs": None}
    suites = list(suites)
    n_of = episodes if isinstance(episodes, dict) else dict.fromkeys(suites, episodes)
    agent_runs, said = check_agents({s: controllers[s] for s in suites}, agent_options, robot)  # nothing written yet
    with contextlib.ExitStack() as locks:
        if len(suites) > 1:
            _lock(locks, Path(out))
        folders = [(s, _open_folder(Path(out) / s, s, seed, n_of[s], controllers[s], agent_options, resume, locks,
                                    robot))
                   for s in suites]
        summaries = {s: _run_one(folder, s, controllers[s], seed, n_of[s], workers, backend, plots, progress,
                                 agent_options, reference, agent_runs, said)
                     for s, folder in folders}
        if len(summaries) > 1:
            text = comparison_table(summaries)
            atomic_write(Path(out) / "comparison.md", text)
            print(f"\n### comparison of {', '.join(summaries)}\n\n{text}", flush=True)
    return summaries


def parse_suite_seeds(text: str) -> list[int]:
    """``--suite-seeds``: ``"100,101,102"`` -> ``[100, 101, 102]``; the words ``development``
    and ``reporting`` stand for :data:`~balance_env.benchmark.suites.DEVELOPMENT_DRAWS` and
    :data:`~balance_env.benchmark.suites.REPORTING_DRAWS` (also as items of a list).
    Non-negative integers, each once, at least one; anything else is a
    :class:`BalanceEnvValueError` naming the bad item."""
    if not isinstance(text, str) or not text.strip():
        raise BalanceEnvValueError(f"--suite-seeds is empty; give comma-separated non-negative integers (e.g. "
                                   f"100,101,102) or one of {', '.join(DRAW_SPLITS)}")
    out: list[int] = []
    for part in text.split(","):
        item = part.strip()
        if not item:
            raise BalanceEnvValueError(f"--suite-seeds {text!r} has an empty item")
        if item.lower() in DRAW_SPLITS:
            values = list(DRAW_SPLITS[item.lower()])
        elif item.isascii() and item.isdigit():
            values = [int(item)]
        elif item.startswith("-") and item[1:].isascii() and item[1:].isdigit():
            raise BalanceEnvValueError(f"--suite-seeds {text!r}: {item} is negative; suite seeds are integers >= 0")
        else:
            raise BalanceEnvValueError(f"--suite-seeds {text!r}: {item!r} is not a non-negative integer (nor one of "
                                       f"{', '.join(DRAW_SPLITS)}); expected e.g. 100,101,102"
                                       f"{did_you_mean(item, DRAW_SPLITS)}")
        for v in values:
            if v in out:
                raise BalanceEnvValueError(f"--suite-seeds {text!r}: suite seed {v} is given twice: its draw would be "
                                           "run and pooled twice")
            out.append(v)
    return out


def draw_folder(out: Path | str, suite: str, seed: int) -> Path:
    """The results folder of one draw: ``out/<suite>/seed-<seed>/``."""
    return Path(out) / suite / f"seed-{int(seed)}"


def _pool(folders: dict[int, ResultsFolder], suite: str, controllers: list[str], episodes: int,
          reference: str | None) -> dict:
    """The suite's draws pooled from what their episode files hold."""
    records, hashes, counts = {}, {}, {}
    for s, folder in folders.items():
        h = folder.manifest["scenario_hash"]
        recs, _ = read_records(folder.episodes_path, folder.scenarios, h)
        records[s] = [r for r in recs if r["controller"] in controllers]
        hashes[s], counts[s] = h, len(folder.scenarios)
    pooled = summarize_draws(records, hashes, counts, reference, controllers=controllers)
    return {"suite": suite, "episodes": episodes, **pooled}


def run_draws(suites: Iterable[str], controllers: dict[str, list[str]], episodes: int | dict[str, int],
              draws: Iterable[int], out: Path, workers: int = 1, resume: bool = False, backend: str = "process",
              plots: bool = False, progress: bool = False, agent_options: dict | None = None,
              reference: str | None = DEFAULT_REFERENCE, robot: str | None = None) -> dict[str, dict]:
    """Run every suite on every scenario draw (suite seed) in ``draws`` and pool them.

    Each draw is a complete results folder, ``out/<suite>/seed-<S>/`` (:func:`draw_folder`:
    manifest, episodes, summary, resumable as a single-seed run's ``out/<suite>/``); every
    folder is locked and checked before anything is written.  Then per suite
    ``out/<suite>/pooled.json`` (:func:`~balance_env.benchmark.stats.summarize_draws`) and
    ``pooled.md``, and, for more than one suite, ``out/pooled.md`` (suites × controllers).
    Every folder written into (each draw's, each ``out/<suite>/``, and ``out`` for more
    than one suite) is locked for the whole run, as in :func:`run_suites`.  Returns, per
    suite, ``{"draws": {S: summary}, "pooled": pooled}``."""
    agent_options = agent_options or {"action_mode": None, "env_kwargs": None}
    suites, draws = list(suites), list(draws)
    if not draws or len(set(draws)) != len(draws) or not all(
            isinstance(s, int) and not isinstance(s, bool) and s >= 0 for s in draws):
        raise BalanceEnvValueError(f"the suite seeds must be distinct non-negative integers, at least one; got {draws}")
    if "envelope" in suites:
        raise BalanceEnvValueError("the envelope suite's scenarios do not depend on the seed: it has no draws to "
                                   "pool; run it without --suite-seeds")
    n_of = episodes if isinstance(episodes, dict) else dict.fromkeys(suites, episodes)
    checked = check_agents({s: controllers[s] for s in suites}, agent_options, robot)  # nothing written yet
    with contextlib.ExitStack() as locks:
        if len(suites) > 1:
            _lock(locks, Path(out))
        results = _run_draws(suites, controllers, n_of, draws, Path(out), workers, resume, backend, plots, progress,
                             agent_options, reference, locks, robot, checked)
    return results


def _run_draws(suites: list[str], controllers: dict[str, list[str]], n_of: dict[str, int], draws: list[int],
               out: Path, workers: int, resume: bool, backend: str, plots: bool, progress: bool,
               agent_options: dict, reference: str | None, locks: contextlib.ExitStack,
               robot: str | None = None, checked: tuple | None = None) -> dict[str, dict]:
    """:func:`run_draws` with ``out`` locked as needed; the other locks are taken into ``locks``;
    ``checked``: what :func:`check_agents` returned."""
    agent_runs, said = checked if checked is not None else (None, None)
    folders: dict[str, dict[int, ResultsFolder]] = {}
    for su in suites:
        base = Path(out) / su
        _lock(locks, base)  # its pooled.json / pooled.md
        for name in ("manifest.json", "episodes.jsonl"):
            if (base / name).exists():
                raise BalanceEnvValueError(f"{base} holds a single-seed run ({name}); the draws of --suite-seeds "
                                           "would be mixed with it: use another --out")
        folders[su] = {s: _open_folder(draw_folder(out, su, s), su, s, n_of[su], controllers[su], agent_options,
                                       resume, locks, robot) for s in draws}
    results: dict[str, dict] = {}
    for su in suites:
        summaries = {s: _run_one(folder, su, controllers[su], s, n_of[su], workers, backend, plots, progress,
                                 agent_options, reference, agent_runs, said)
                     for s, folder in folders[su].items()}
        pooled = _pool(folders[su], su, controllers[su], n_of[su], reference)
        base = Path(out) / su
        text = pooled_report(pooled, su, base)
        atomic_write(base / "pooled.json", json.dumps(pooled, indent=1))
        atomic_write(base / "pooled.md", text)
        print(f"\n{text}", flush=True)
        results[su] = {"draws": summaries, "pooled": pooled}
    if len(results) > 1:  # out is locked by the caller
        text = pooled_comparison_table({su: r["pooled"] for su, r in results.items()})
        atomic_write(Path(out) / "pooled.md", text)
        print(f"\n### pooled comparison of {', '.join(results)}\n\n{text}", flush=True)
    return results


def prog_name(command: str = "balance-evaluate", argv0: str | None = None) -> str:
    """The program name of usage and error lines: the script's file name when run as one
    (``python evaluate.py``: ``evaluate.py``), else ``command`` (the console script
    ``balance-evaluate``, ``python -m balance_env.benchmark.cli``, :func:`main` called
    from Python)."""
    argv0 = (sys.argv[0] if sys.argv else "") if argv0 is None else argv0
    name = os.path.basename(argv0 or "")
    return name if name.endswith(".py") and name not in ("cli.py", "__main__.py") else command


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog=prog_name(), description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--suite", default=DEFAULT_SUITES, help=f"comma-separated suites (default {DEFAULT_SUITES})")
    ap.add_argument("--controllers", default=None,
                    help="comma-separated: open_loop, cog_jacobian, legs_only, ankles_only, cog_jacobian_clamped, "
                         "cog_jacobian_world, cog_jacobian_guarded, joint_residual, ppo:PATH, sac:PATH, ppo:NAME "
                         "(a bundled agent), and every name of balance_env.controllers.CONTROLLERS (default: "
                         f"{', '.join(DEFAULT_ANALYTIC)}; {', '.join(DEFAULT_AGENTS.values())} in "
                         f"{', '.join(AGENT_SUITES)}; open_loop, cog_jacobian and every bundled agent of the "
                         "pattern in the other suites: stand-levels, walk-levels, ...)")
    ap.add_argument("--episodes", type=int, default=None,
                    help="episodes per level (level suites) or in all (default: 10 per level / 40 in all for the "
                         "discriminating suites, 8 per level for stand-sustained, 4 for the others: stand-levels, ...)")
    ap.add_argument("--add-controllers", default=None, metavar="LIST",
                    help="comma-separated controllers run in every suite besides --controllers (or the defaults), "
                         "e.g. the variants cog_jacobian_guarded,cog_jacobian_zrel,cog_jacobian_soft,"
                         "cog_jacobian_zmp,cog_jacobian_filtered; 'bundled' adds every bundled agent of each "
                         "suite's pattern (stand agents to stand-* suites, walk agents to walk-*) not run already")
    ap.add_argument("--reference", default=DEFAULT_REFERENCE, metavar="NAME",
                    help=f"the controller the others are compared with, paired on the same scenarios (fall-rate "
                         f"difference, bootstrap interval, McNemar p) (default {DEFAULT_REFERENCE})")
    ap.add_argument("--seed", type=int, default=None, help="scenario seed (default 0)")
    ap.add_argument("--robot", default=None, metavar="NAME",
                    help=f"the robot every suite runs on: {', '.join(robot_names())} or one registered "
                         f"with balance_env.robot.register_robot (default {DEFAULT_ROBOT}); the scenarios and the "
                         "manifest name it; the bundled agents (HOAP-1's) are left out of the defaults on another")
    ap.add_argument("--suite-seeds", default=None, metavar="LIST",
                    help="run every suite on several scenario draws and pool them: comma-separated suite seeds "
                         "(e.g. 100,101,102), or 'development' (" + ",".join(map(str, DRAW_SPLITS["development"]))
                         + ") or 'reporting' (" + ",".join(map(str, DRAW_SPLITS["reporting"])) + "); each draw's "
                         "results in --out/<suite>/seed-<S>/, the pooled ones in --out/<suite>/pooled.json/.md "
                         "(excludes --seed)")
    ap.add_argument("--out", type=Path, default=Path("results"), help="output folder (default results/)")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="parallel worker processes (default: 2, or 1 on a single core); results do not depend on it")
    ap.add_argument("--backend", choices=("process", "ray"), default="process", help="process pool or a Ray cluster")
    ap.add_argument("--resume", action="store_true", help="continue an interrupted run: done episodes are skipped")
    ap.add_argument("--agent-action-mode", default=None, metavar="MODE",
                    help=f"action mode of agents saved without this project's config.yml (e.g. trained by "
                         f"rl-baselines3-zoo): one of {', '.join(ACTION_MODES)}")
    ap.add_argument("--agent-env-kwargs", default=None, metavar="JSON",
                    help="BalanceEnv arguments of such agents, a JSON object (e.g. '{\"residual_scale\": 5e-5}')")
    ap.add_argument("--agent-env-id", default=None, metavar="ID",
                    help="the registered id such agents were trained on (e.g. balance_env/HOAP1Stand-v2): its "
                         "observation layout (observation_extras) under --agent-env-kwargs; without it, a model "
                         "saved without its config.yml is scored in the registered layout its observation size "
                         "names (checked before any episode)")
    ap.add_argument("--trust-agent", action="store_true",
                    help="load agents with SB3's full loader, which unpickles objects from the agent's files and so "
                         "runs any code they carry; only for files you made or trust (default: the safe loader, "
                         "balance_env.agents.safeload, which unpickles nothing from a model.zip)")
    ap.add_argument("--no-plots", action="store_true",
                    help="skip the PNG plots (skipped anyway, with a note, where matplotlib is not installed: "
                         "pip install 'balance_env[plots]')")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    return ap


def _prepare(args) -> tuple[list[str], dict[str, list[str]], dict]:
    suites = _split(args.suite, "suite")
    for s in suites:
        get_suite(s)  # an unknown one: the error lists the suites
    if args.robot is not None:
        get_robot(args.robot)  # an unknown one: the error lists the robots; a broken one fails here
    if args.episodes is not None and args.episodes < 1:
        raise BalanceEnvValueError(f"--episodes must be >= 1, got {args.episodes}")
    if args.workers < 1:
        raise BalanceEnvValueError(f"--workers must be >= 1, got {args.workers}")
    agent_options = _agent_options(args.agent_action_mode, args.agent_env_kwargs, args.agent_env_id)
    if args.controllers is None:
        per_suite = {s: default_controllers(s, args.robot) for s in suites}
    else:
        given = _split(args.controllers, "controllers")
        per_suite = {s: given for s in suites}
    if args.add_controllers is not None:
        extra = _split(args.add_controllers, "add-controllers")
        for su in suites:
            both = [c for c in extra if c in per_suite[su]]
            if both:
                raise BalanceEnvValueError(f"--add-controllers names {', '.join(both)}, which suite {su} runs "
                                           "already: every episode would be run and counted twice")
            named = [c for c in extra if c != BUNDLED]
            if BUNDLED in extra:  # the suite pattern's bundled agents that it does not run already
                named += [c for c in bundled_controllers(su) if c not in per_suite[su] and c not in named]
            per_suite[su] = [*per_suite[su], *named]
    for c in dict.fromkeys(c for cs in per_suite.values() for c in cs):
        _check_controller(c, agent_options["action_mode"], extra=args.add_controllers is not None)
    if args.reference != DEFAULT_REFERENCE and not any(args.reference in cs for cs in per_suite.values()):
        given = list(dict.fromkeys(c for cs in per_suite.values() for c in cs))
        raise BalanceEnvValueError(f"--reference {args.reference!r} is not among the controllers "
                                   f"({', '.join(given)}){did_you_mean(args.reference, given)}")
    if any(v is not None for v in agent_options.values()) and not any(
            is_agent(c) for cs in per_suite.values() for c in cs):
        raise BalanceEnvValueError("--agent-action-mode/--agent-env-kwargs/--agent-env-id apply to agents, but no "
                                   "ALGO:PATH controller is given")
    if args.backend == "ray" and importlib.util.find_spec("ray") is None:
        raise BalanceEnvValueError("--backend ray needs Ray: pip install 'balance_env[ray]'")
    return suites, per_suite, agent_options


def _check_controller(name: str, action_mode: str | None, extra: bool = False) -> None:
    """:func:`~balance_env.benchmark.runner.check_controller`, its error about an unknown
    name or a missing agent file ending in "did you mean ..." when a known name is close:
    a named controller, a bundled agent (``ALGO:NAME``; not for a path), and with
    ``extra`` (``--add-controllers``) the word ``bundled``."""
    try:
        check_controller(name, action_mode)
    except BalanceEnvError as exc:
        if not isinstance(name, str) or len(exc.args) != 1 or not isinstance(exc.args[0], str):
            raise
        target = name.partition(":")[2] if is_agent(name) else name
        if "/" in target or "\\" in target or target.endswith(".zip"):  # a path: no guessing
            raise
        known = [*controller_names(), *([BUNDLED] if extra else [])]
        with contextlib.suppress(Exception):  # bundled agents need the rl extra
            known += bundled_controllers()
        hint = did_you_mean(name, known)
        if not hint:
            raise
        raise type(exc)(f"{exc.args[0]}{hint}") from exc


def _plots_available(prog: str) -> bool:
    """Whether matplotlib can be imported; if not, a one-line note says the PNG plots are skipped."""
    if importlib.util.find_spec("matplotlib") is not None:
        return True
    print(f"{prog}: note: matplotlib is not installed, so the PNG plots are skipped (pip install "
          "'balance_env[plots]' for them; --no-plots silences this note)", file=sys.stderr, flush=True)
    return False


def _draws(args) -> list[int] | None:
    """The suite seeds of ``--suite-seeds`` (None: a single-seed run of ``--seed``)."""
    if args.seed is not None and args.seed < 0:
        raise BalanceEnvValueError(f"--seed must be >= 0, got {args.seed}")
    if args.suite_seeds is None:
        return None
    if args.seed is not None:
        raise BalanceEnvValueError(f"--seed {args.seed} and --suite-seeds {args.suite_seeds} exclude each other: "
                                   "--seed runs one draw into --out/<suite>/, --suite-seeds several into "
                                   "--out/<suite>/seed-<S>/")
    draws = parse_suite_seeds(args.suite_seeds)
    if "envelope" in _split(args.suite, "suite"):
        raise BalanceEnvValueError("the envelope suite's scenarios do not depend on the seed: it has no draws to "
                                   "pool; run it without --suite-seeds")
    return draws


#: The environment variable the agents' loader reads (``balance_env.agents.safeload.TRUST_ENV``).
_TRUST_ENV = "BALANCE_ENV_TRUST_AGENT"


def main(argv=None) -> int:
    """The command line; returns the exit status (2: bad input, 130: interrupted)."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:  # started in the background: Ctrl-C/kill -INT must work
        signal.signal(signal.SIGINT, signal.default_int_handler)
    ap = build_parser()
    args = ap.parse_args(argv)
    before = os.environ.get(_TRUST_ENV)
    if args.trust_agent:  # read by balance_env.agents.safeload.trusted(), in this process and its workers
        os.environ[_TRUST_ENV] = "1"
    try:
        draws = _draws(args)
        suites, per_suite, agent_options = _prepare(args)
        episodes = args.episodes if args.episodes is not None else {s: default_episodes(s) for s in suites}
        plots = not args.no_plots and _plots_available(ap.prog)
        if draws is None:
            run_suites(suites, per_suite, episodes, 0 if args.seed is None else args.seed, args.out, args.workers,
                       args.resume, args.backend, plots, not args.quiet, agent_options, args.reference, args.robot)
        else:
            run_draws(suites, per_suite, episodes, draws, args.out, args.workers, args.resume, args.backend,
                      plots, not args.quiet, agent_options, args.reference, args.robot)
    except BalanceEnvWriteError as exc:
        print(f"{ap.prog}: error: {exc}; the episodes written before it are kept (rerun with --resume to "
              "continue)", file=sys.stderr)
        return 2
    except BalanceEnvError as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if exc.errno not in DISK_FULL:
            raise
        where = exc.filename or "a file"  # a write none of the above names
        print(f"{ap.prog}: error: {write_error(where, exc)}; the episodes written before it are kept (rerun with "
              "--resume to continue)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\ninterrupted: the episodes written so far are kept; rerun with --resume to continue", file=sys.stderr)
        return 130
    finally:
        if args.trust_agent:  # main() called in-process leaves the caller's environment as it was
            if before is None:
                os.environ.pop(_TRUST_ENV, None)
            else:
                os.environ[_TRUST_ENV] = before
    return 0


if __name__ == "__main__":
    sys.exit(main())
