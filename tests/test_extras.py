"""The extras do what the README says they do, and the small things a new user trips on
(issue 20, item 11).

Each extra is checked in a venv of its own that holds exactly what ``pip install
'.[EXTRA]'`` would put there, and nothing else: the requirement closure of the core and
the extra is resolved from ``pyproject.toml`` and the installed metadata (markers and
extras evaluated as pip does), and the installed distributions of that closure are
linked into a ``--without-pip`` venv (no ``--system-site-packages``) from the files
their ``RECORD`` lists.  No download, no build, about a second a venv; what an extra
lacks shows as an ``ImportError`` there:

* ``[rl]`` scores agents with ``balance-evaluate`` (without matplotlib: the plots are
  skipped with a note);
* ``[video]`` makes Gymnasium's ``RecordVideo`` write an mp4 (it needs moviepy);
* ``[zoo]`` imports ``rl_zoo3.enjoy`` (which needs requests, undeclared by rl_zoo3).

Besides: evaluate without matplotlib (in-process), the usage line's program name, and
``gym.make(id, episode_duration=T)`` longer than the id's registered ``max_episode_steps``.
"""

from __future__ import annotations

import importlib.metadata
import importlib.util
import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

import balance_env
from balance_env.benchmark import cli

ROOT = Path(__file__).resolve().parents[1]
PROJECT = canonicalize_name("balance_env")


# ------------------------------------------------------------------ venvs of one extra
def _pyproject() -> dict:
    import tomllib  # Python >= 3.11

    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def project_requirements(*extras: str) -> list[Requirement]:
    """The core requirements and those of ``extras``, self-references
    (``balance_env[rl]``) expanded."""
    cfg = _pyproject()
    out = [Requirement(r) for r in cfg["dependencies"]]
    todo, seen = list(extras), set()
    while todo:
        extra = todo.pop()
        if extra in seen:
            continue
        seen.add(extra)
        for text in cfg["optional-dependencies"][extra]:
            req = Requirement(text)
            if canonicalize_name(req.name) == PROJECT:
                todo += sorted(req.extras)
            else:
                out.append(req)
    return out


def _site_packages() -> list[str]:
    paths = sysconfig.get_paths()
    return list(dict.fromkeys([paths["purelib"], paths["platlib"]]))


def _installed() -> dict[str, importlib.metadata.Distribution]:
    out: dict[str, importlib.metadata.Distribution] = {}
    for dist in importlib.metadata.distributions(path=_site_packages()):
        out.setdefault(canonicalize_name(dist.metadata["Name"]), dist)
    return out


def closure(roots: list[Requirement]) -> set[str]:
    """The distributions pip would install for ``roots`` (canonical names), resolved
    against what is installed here; a requirement that is missing or whose installed
    version does not satisfy it fails the test (run ``make install``)."""
    installed = _installed()
    extras_of: dict[str, set[str]] = {}
    problems: list[str] = []
    stack = [(r, "pyproject.toml") for r in roots if r.marker is None or r.marker.evaluate({"extra": ""})]
    while stack:
        req, by = stack.pop()
        name = canonicalize_name(req.name)
        dist = installed.get(name)
        if dist is None:
            problems.append(f"{req} (required by {by}) is not installed")
            continue
        if not req.specifier.contains(dist.version, prereleases=True):
            problems.append(f"{req} (required by {by}): {dist.version} is installed")
        new = ({"", *req.extras} if name not in extras_of else set(req.extras)) - extras_of.get(name, set())
        if not new:
            continue
        extras_of.setdefault(name, set()).update(new)
        for text in dist.requires or []:
            sub = Requirement(text)
            if any(sub.marker is None and e == "" or sub.marker is not None and sub.marker.evaluate({"extra": e})
                   for e in new):
                stack.append((sub, name))
    if problems:
        pytest.fail(f"{sys.prefix} does not hold what pyproject.toml asks for (make install):\n  "
                    + "\n  ".join(sorted(set(problems))))
    return set(extras_of)


def _link(src: Path, dst: Path, entries: list[tuple[tuple[str, ...], str]], keep: set[str], depth: int) -> None:
    """Link into ``dst`` the parts of ``src`` owned by ``keep`` only: a folder whose
    recorded files all belong to ``keep`` as one link, a shared folder entry by entry."""
    groups: dict[str, list[tuple[tuple[str, ...], str]]] = {}
    for parts, owner in entries:
        groups.setdefault(parts[depth], []).append((parts, owner))
    for name, sub in groups.items():
        owners = {o for _, o in sub}
        if not owners & keep or not (src / name).exists():
            continue
        if owners <= keep or all(len(p) == depth + 1 for p, _ in sub):
            (dst / name).symlink_to(src / name)
        else:
            (dst / name).mkdir()
            _link(src / name, dst / name, [e for e in sub if len(e[0]) > depth + 1], keep, depth + 1)


def extra_venv(tmp_path: Path, *extras: str) -> Path:
    """A venv of the core and ``extras`` only (and this project, as installed here);
    returns its python."""
    keep = closure(project_requirements(*extras)) | {PROJECT}
    venv = tmp_path / f"venv-{'-'.join(extras) or 'core'}"
    base = getattr(sys, "_base_executable", sys.executable)
    subprocess.run([base, "-m", "venv", "--without-pip", str(venv)], check=True, capture_output=True)
    (dst,) = {Path(p) for p in (venv / "lib").glob("python*/site-packages")}
    for src in _site_packages():
        entries = []
        for dist in importlib.metadata.distributions(path=[src]):
            owner = canonicalize_name(dist.metadata["Name"])
            entries += [(Path(f).parts, owner) for f in dist.files or () if not str(f).startswith("..")]
        _link(Path(src), dst, entries, keep, 0)
    return venv / "bin" / "python"


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1")
    return env


def _run(args, cwd: Path, timeout: float = 300) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(a) for a in args], cwd=cwd, env=_env(), capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"{args[:3]} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def test_every_extra_is_in_all():
    cfg = _pyproject()["optional-dependencies"]
    everything = {canonicalize_name(r.name) for r in project_requirements("all")}
    for extra in set(cfg) - {"all", "dev"}:
        assert {canonicalize_name(r.name) for r in project_requirements(extra)} <= everything, extra


def test_the_extra_venv_holds_the_closure_and_nothing_else(tmp_path):
    py = extra_venv(tmp_path)  # the core alone
    code = ("import importlib.util as u, json; print(json.dumps({m: u.find_spec(m) is not None for m in "
            "('numpy', 'mujoco', 'gymnasium', 'balance_env', 'torch', 'matplotlib', 'pytest', 'moviepy')}))")
    found = json.loads(_run([py, "-c", code], tmp_path).stdout)
    assert found == {"numpy": True, "mujoco": True, "gymnasium": True, "balance_env": True, "torch": False,
                     "matplotlib": False, "pytest": False, "moviepy": False}


EVALUATE_SCRIPT = """#!{python}
import re
import sys

from balance_env.benchmark.cli import main

if __name__ == "__main__":
    sys.argv[0] = re.sub(r"(-script\\.pyw|\\.exe)?$", "", sys.argv[0])
    sys.exit(main())
"""


@pytest.mark.slow
def test_rl_extra_scores_an_agent_without_matplotlib(tmp_path):
    """``pip install '.[rl]'`` "scores ppo:/sac: agents": balance-evaluate runs a bundled
    agent; without matplotlib (not in ``[rl]``) the plots are skipped with one note."""
    py = extra_venv(tmp_path, "rl")
    script = py.parent / "balance-evaluate"  # as pip writes a console script
    script.write_text(EVALUATE_SCRIPT.format(python=py))
    script.chmod(0o755)
    out = tmp_path / "results"
    proc = _run([script, "--suite", "stand-model-error", "--episodes", "1", "--workers", "1", "--quiet",
                 "--controllers", "open_loop,ppo:stand_residual_ppo", "--out", out], tmp_path)
    has_matplotlib = "True" in _run([py, "-c", "import importlib.util as u; print(u.find_spec('matplotlib') is not "
                                     "None)"], tmp_path).stdout
    summary = (out / "stand-model-error" / "summary.md").read_text()
    assert "ppo:stand_residual_ppo" in summary and "open_loop" in summary
    if not has_matplotlib:
        note = [line for line in proc.stderr.splitlines() if "matplotlib" in line]
        assert note == ["balance-evaluate: note: matplotlib is not installed, so the PNG plots are skipped (pip "
                        "install 'balance_env[plots]' for them; --no-plots silences this note)"], proc.stderr
        assert not list(out.rglob("*.png"))


def _gl_missing() -> str | None:
    """Why MuJoCo cannot make an offscreen GL context here (``MUJOCO_GL``), or None."""
    code = "import mujoco; c = mujoco.GLContext(8, 8); c.make_current(); c.free()"
    proc = subprocess.run([sys.executable, "-c", code], env=_env(), capture_output=True, text=True, timeout=120)
    if proc.returncode == 0:
        return None
    last = (proc.stderr.strip().splitlines() or ["?"])[-1]
    return f"no offscreen GL backend (MUJOCO_GL={_env()['MUJOCO_GL']}): {last}"


RECORD_VIDEO = """
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium.wrappers import RecordVideo

import balance_env  # noqa: F401  (registers the ids; Gymnasium 1.x loads no plugins)

folder = Path(sys.argv[1])
env = gym.make("balance_env/HOAP1Stand-v2", render_mode="rgb_array", width=64, height=48)
env = RecordVideo(env, str(folder), episode_trigger=lambda k: True, disable_logger=True)
env.reset(seed=0)
for _ in range(5):
    env.step(np.zeros(env.action_space.shape, np.float32))
env.close()
(video,) = folder.glob("*.mp4")
data = video.read_bytes()
assert data[4:8] == b"ftyp" and len(data) > 500, (video, len(data))
print("video ok", video.name, len(data))
"""


@pytest.mark.slow
def test_video_extra_makes_record_video_write_an_mp4(tmp_path):
    """``[video]``: Gymnasium's RecordVideo (it imports moviepy) over a registered id."""
    py = extra_venv(tmp_path, "video")
    why = _gl_missing()
    if why:
        pytest.skip(why)
    assert "video ok" in _run([py, "-c", RECORD_VIDEO, tmp_path / "videos"], tmp_path).stdout


@pytest.mark.slow
def test_zoo_extra_imports_rl_zoo3_enjoy(tmp_path):
    """``[zoo]``: ``python -m rl_zoo3.enjoy`` imports rl_zoo3.load_from_hub, which needs requests."""
    py = extra_venv(tmp_path, "zoo")
    code = "import rl_zoo3.enjoy, rl_zoo3.train; print('zoo ok')"
    assert "zoo ok" in _run([py, "-c", code], tmp_path).stdout


# ------------------------------------------------------------------ evaluate without matplotlib
TINY = ["--suite", "stand-model-error", "--controllers", "open_loop", "--episodes", "1", "--workers", "1", "--quiet"]


def _without_matplotlib(monkeypatch):
    real = importlib.util.find_spec

    def find_spec(name, *args, **kwargs):
        return None if name.partition(".")[0] == "matplotlib" else real(name, *args, **kwargs)

    monkeypatch.setattr(importlib.util, "find_spec", find_spec)


def test_evaluate_without_matplotlib_skips_the_plots_with_one_note(tmp_path, monkeypatch, capsys):
    _without_matplotlib(monkeypatch)
    assert cli.main([*TINY, "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err
    assert err.count("matplotlib is not installed, so the PNG plots are skipped") == 1, err
    assert not list((tmp_path / "a").rglob("*.png"))
    assert ".png" not in (tmp_path / "a" / "stand-model-error" / "summary.md").read_text()
    # --no-plots: no note
    assert cli.main([*TINY, "--no-plots", "--out", str(tmp_path / "b")]) == 0
    assert "matplotlib" not in capsys.readouterr().err


def test_evaluate_with_matplotlib_still_plots(tmp_path):
    pytest.importorskip("matplotlib")
    assert cli.main([*TINY, "--out", str(tmp_path)]) == 0
    assert (tmp_path / "stand-model-error" / "fall_rate.png").is_file()


# ------------------------------------------------------------------ program names
@pytest.mark.parametrize(("argv0", "prog"), [
    ("/x/.venv/bin/balance-evaluate", "balance-evaluate"),
    ("evaluate.py", "evaluate.py"),
    ("/repo/evaluate.py", "evaluate.py"),
    ("/repo/balance_env/benchmark/cli.py", "balance-evaluate"),  # python -m balance_env.benchmark.cli
    ("/x/bin/pytest", "balance-evaluate"),  # main() called from Python
    ("", "balance-evaluate"),
])
def test_prog_name(argv0, prog):
    assert cli.prog_name(argv0=argv0) == prog


def test_usage_names_the_command_that_was_run(tmp_path):
    proc = _run([sys.executable, ROOT / "evaluate.py", "--help"], tmp_path)
    assert proc.stdout.startswith("usage: evaluate.py ")
    script = Path(sys.executable).parent / "balance-evaluate"
    if script.is_file():  # the console script of this venv's install
        proc = subprocess.run([str(script), "--suite", "stand-levls"], cwd=tmp_path, env=_env(), capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 2
        assert proc.stderr.startswith("balance-evaluate: error: unknown suite 'stand-levls'"), proc.stderr
        assert proc.stderr.rstrip().endswith("did you mean 'stand-levels'?"), proc.stderr


# ------------------------------------------------------------------ episode_duration and the TimeLimit
def test_episode_duration_longer_than_the_registered_limit_is_not_cut(tmp_path):
    """The ids register ``max_episode_steps`` for their default episode (1000 steps = 10 s
    standing); ``episode_duration=15.0`` extends it (before: cut at 10 s, silently)."""
    env = gym.make(balance_env.STAND_ID, episode_duration=15.0, pushes=None)
    assert env.spec.max_episode_steps == 1500
    env.reset(seed=0)
    zero = np.zeros(env.action_space.shape, np.float32)
    steps = 0
    while True:
        _, _, term, trunc, info = env.step(zero)
        steps += 1
        if steps == 1000:
            assert not (term or trunc), "cut at the registered 10 s"
        if term or trunc:
            break
    assert (steps, info["time"], term, trunc) == (1500, pytest.approx(15.0), False, True)
    assert gym.make(env.spec).spec.max_episode_steps == 1500  # the spec makes the same env again
    env.close()


@pytest.mark.parametrize(("env_id", "kwargs", "limit"), [
    (balance_env.STAND_ID, {}, 1000),  # the default episodes keep the registered limit
    (balance_env.STAND_ID_V0, {}, 1000),
    (balance_env.WALK_ID, {}, 1100),
    (balance_env.WALK_ID_V1, {}, 1100),
    (balance_env.STAND_ID, {"episode_duration": 5.0}, 1000),  # shorter: the env truncates it itself
    (balance_env.STAND_ID, {"control_period": 0.02, "episode_duration": 15.0}, 1000),  # 750 steps fit
    (balance_env.STAND_ID, {"control_period": 0.005}, 2000),  # 10 s of 5 ms steps
    (balance_env.WALK_ID, {"episode_duration": 12.0}, 1200),
    (balance_env.STAND_ID, {"episode_duration": 15.0, "max_episode_steps": 200}, 200),  # a given limit wins
    (balance_env.STAND_ID, {"episode_duration": 15.0, "max_episode_steps": -1}, None),  # none at all
])
def test_time_limit_of_gym_make(env_id, kwargs, limit):
    env = gym.make(env_id, **kwargs)
    assert env.spec.max_episode_steps == limit
    assert env.spec.additional_wrappers == ()  # the hook adds no wrapper
    assert gym.spec(env_id).max_episode_steps in (1000, 1100)  # the registry is as it was
    env.close()
