"""A fresh, non-editable install works from another directory (issue 11, acceptance).

A clone of this repository (its committed HEAD) is pip-installed with the ``rl`` extra
(the agents, as the README's ``pip install '.[rl]'``; no matplotlib) into a new venv (no
``--system-site-packages``: a missing dependency must show), and from an unrelated
folder: ``gym.make`` of both ids, ``balance-evaluate --suite stand-levels --episodes 1``
(it scores the bundled agents and, without matplotlib, skips the plots with a note),
``balance-train --timesteps 2048``, and loading every bundled agent.

pip may reuse the machine's cache and the CPU torch wheel on disk (it is installed first,
pinned to the running version, so pip never pulls a CUDA build).  About 2 min on a loaded
2-core machine; ``BALANCE_ENV_SKIP_INSTALL_TEST=1`` skips it.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]

CHECK_ENVS = """
import sys
import gymnasium as gym
import numpy as np
import balance_env
assert "site-packages" in balance_env.__file__, balance_env.__file__
for env_id in (balance_env.STAND_ID, balance_env.WALK_ID):
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    obs, r, term, trunc, info = env.step(np.zeros(env.action_space.shape, np.float32))
    assert obs.shape == env.observation_space.shape and not term
    env.close()
print("envs ok")
"""

CHECK_AGENTS = """
import numpy as np
from balance_env.agents import bundled_agents, load_agent
import balance_env.agents
assert "site-packages" in balance_env.agents.__file__, balance_env.agents.__file__
names = bundled_agents()
assert len(names) >= 3, names
for name in names:
    agent = load_agent(f"ppo:{name}")
    env = agent.make_env()
    obs, _ = env.reset(seed=1)
    assert agent.predict(obs).shape == env.action_space.shape
    env.close()
print("agents ok:", ", ".join(names))
"""


def _run(cmd, cwd, env, timeout=900):
    t0 = time.perf_counter()
    proc = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"{cmd} failed ({proc.returncode}):\n{proc.stdout[-4000:]}\n{proc.stderr[-4000:]}"
    shown = [Path(str(c)).name if i == 0 else str(c) for i, c in enumerate(cmd[:4])]
    print(f"{time.perf_counter() - t0:7.1f} s  {' '.join(shown[:2] if '-c' in shown else shown)}")
    return proc


@pytest.mark.slow
def test_fresh_non_editable_install_works_elsewhere(tmp_path):
    if os.environ.get("BALANCE_ENV_SKIP_INSTALL_TEST"):
        pytest.skip("BALANCE_ENV_SKIP_INSTALL_TEST is set")
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs git and a git checkout to clone")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env.update(MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1",
               MKL_NUM_THREADS="1", PIP_DISABLE_PIP_VERSION_CHECK="1")
    clone, venv, elsewhere = tmp_path / "clone", tmp_path / "venv", tmp_path / "elsewhere"
    _run(["git", "clone", "-q", "--no-hardlinks", ROOT, clone], tmp_path, env)
    base = getattr(sys, "_base_executable", sys.executable)
    _run([base, "-m", "venv", venv], tmp_path, env)
    py, bin_ = venv / "bin" / "python", venv / "bin"
    env["PATH"] = f"{bin_}{os.pathsep}{env.get('PATH', '')}"
    _run([py, "-m", "pip", "install", "-q", f"torch=={torch.__version__.split('+')[0]}"], tmp_path, env)
    _run([py, "-m", "pip", "install", "-q", f"{clone}[rl]"], tmp_path, env)
    shutil.rmtree(clone)  # nothing may still point into the source tree
    elsewhere.mkdir()
    assert "envs ok" in _run([py, "-c", CHECK_ENVS], elsewhere, env).stdout
    proc = _run([bin_ / "balance-evaluate", "--suite", "stand-levels", "--episodes", "1", "--out",
                 elsewhere / "results"], elsewhere, env)
    assert any((elsewhere / "results").rglob("*"))
    has_matplotlib = _run([py, "-c", "import importlib.util as u; print(u.find_spec('matplotlib') is not None)"],
                          elsewhere, env).stdout.strip() == "True"
    if not has_matplotlib:  # [rl] scores agents without [plots]: the PNGs are skipped with one note
        assert proc.stderr.count("balance-evaluate: note: matplotlib is not installed") == 1, proc.stderr
        assert not list((elsewhere / "results").rglob("*.png"))
    usage = _run([bin_ / "balance-evaluate", "--help"], elsewhere, env).stdout
    assert usage.startswith("usage: balance-evaluate "), usage[:200]
    _run([bin_ / "balance-train", "--timesteps", "2048", "--out", elsewhere / "run", "--no-progress", "--verbose", "0"],
         elsewhere, env)
    assert (elsewhere / "run" / "final_model.zip").is_file() and (elsewhere / "run" / "config.yml").is_file()
    assert "agents ok" in _run([py, "-c", CHECK_AGENTS], elsewhere, env).stdout


def test_every_subpackage_is_listed_in_pyproject():
    """pyproject.toml lists the packages by hand (the package-dir mapping of agents/ rules out
    automatic discovery): a new subpackage of balance_env must be added there."""
    import tomllib

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "balance_env").rglob("__init__.py")
             if "__pycache__" not in p.parts}
    assert found | {"balance_env.agents"} == listed
    assert cfg["package-dir"] == {"balance_env.agents": "agents"}
