"""Issue 11 §2, issue 20 item 4: the project's modules import each other at module level,
in a graph without cycles, and the core never imports the RL layer.

Read with ``ast``, not imported: every module of ``balance_env/`` (the core), of
``agents/`` (installed as ``balance_env.agents``) and of ``scripts/`` (and the
``train.py`` / ``evaluate.py`` wrappers at the root).  Every ``import`` / ``from …
import`` of a project module anywhere in a module (top level, under ``if``/``try``,
inside functions and classes) is an edge of the module graph; a script's ``import
plot_training`` is an edge to its sibling script (``scripts/`` is on ``sys.path`` when it
runs).

* no import cycle among the project's modules;
* no import inside a function or class body (where one hides a cycle or a slow first
  call), except of the optional heavy dependencies of :data:`HEAVY`, each with its
  reason; a few imports in files that other changes own are listed, with their file,
  in :data:`PENDING` until those files move them up;
* no core module (``balance_env`` but ``balance_env.agents``) imports ``balance_env.agents``:
  the benchmark reaches ``ppo:`` / ``sac:`` policies through the loaders of
  :mod:`balance_env.policies` (entry points);
* importing ``balance_env.agents`` (or the benchmark) imports neither torch nor SB3.
"""

import ast
import json
import subprocess
import sys
from pathlib import Path

import balance_env.agents

import balance_env

ROOT_DIR = Path(__file__).resolve().parents[1]
PACKAGE = Path(balance_env.__file__).resolve().parent
AGENTS = Path(balance_env.agents.__file__).resolve().parent  # the repository's agents/ (editable) or the installed one
ROOT = "balance_env"
RL = "balance_env.agents"

#: Optional heavy dependencies, imported inside the function that needs them (top-level name -> why).
HEAVY = {
    "torch": "the rl extra; importing balance_env.agents must not load it (seconds, hundreds of MB)",
    "stable_baselines3": "the rl extra, as torch (it imports torch)",
    "matplotlib": "the plots extra; evaluate without it skips the PNGs",
    "ray": "the ray extra (--backend ray); absent by default",
    "imageio": "the video extra (the paper's GIF/MP4 frames)",
    "tqdm": "progress bars only; evaluate runs without it",
}
#: (file relative to the repository, imported module) -> why it is still inside a function:
#: files other changes own at the time of writing; move the import to the top there, then
#: delete its entry here.
PENDING: dict[tuple[str, str], str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    trees = [(PACKAGE, [ROOT]), (AGENTS, [ROOT, "agents"])]
    for base, prefix in trees:
        for path in sorted(base.rglob("*.py")):
            rel = path.relative_to(base).with_suffix("")
            if base == PACKAGE and rel.parts[0] == "agents":
                continue  # an installed copy of agents/: read as AGENTS
            parts = [*prefix, *rel.parts]
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    for path in [*sorted((ROOT_DIR / "scripts").glob("*.py")), ROOT_DIR / "train.py", ROOT_DIR / "evaluate.py"]:
        if path.is_file():
            out[f"script:{path.stem}"] = path
    return out


MODULES = _modules()
SCRIPTS = {name.partition(":")[2] for name in MODULES if name.startswith("script:")}


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _where(name: str) -> str:
    path = MODULES[name]
    for base in (ROOT_DIR, PACKAGE.parent):
        try:
            return str(path.relative_to(base))
        except ValueError:
            continue
    return str(path)


def _targets(module: str, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The modules an import statement in ``module`` names (project modules by their
    name in :data:`MODULES`, others by their dotted name)."""
    if isinstance(node, ast.Import):
        names = [n.name for n in node.names]
    elif node.level:
        base = module.split(".") if _is_package(module) else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
        names = [f"{target}.{a.name}" if f"{target}.{a.name}" in MODULES else target for a in node.names]
    else:
        target = node.module or ""
        names = [f"{target}.{a.name}" if f"{target}.{a.name}" in MODULES else target for a in node.names]
    out = []
    for n in names:
        if module.startswith("script:") and n.split(".")[0] in SCRIPTS:
            out.append(f"script:{n.split('.')[0]}")
        else:
            out.append(n)
    return out


def _project(target: str) -> str | None:
    """The project module ``target`` loads (itself, or its closest package in the tree)."""
    if target.startswith("script:"):
        return target
    if not (target == ROOT or target.startswith(ROOT + ".")):
        return None
    while target not in MODULES and "." in target:
        target = target.rsplit(".", 1)[0]
    return target if target in MODULES else None


class _Imports(ast.NodeVisitor):
    def __init__(self, module: str):
        self.module = module
        self.edges: set[str] = set()
        self.hidden: list[tuple[int, str]] = []  # (line, module) imported inside a function or class
        self._depth = 0

    def _nested(self, node):
        self._depth += 1
        self.generic_visit(node)
        self._depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = visit_ClassDef = _nested

    def _import(self, node):
        for target in sorted(set(_targets(self.module, node))):
            project = _project(target)
            if project is not None and project != self.module:
                self.edges.add(project)
            if self._depth and (project is not None or target.split(".")[0] not in HEAVY):
                self.hidden.append((node.lineno, target))

    visit_Import = visit_ImportFrom = _import


def _graph() -> tuple[dict[str, set[str]], dict[str, list[tuple[int, str]]]]:
    edges, hidden = {}, {}
    for name, path in MODULES.items():
        v = _Imports(name)
        v.visit(ast.parse(path.read_text(), filename=str(path)))
        edges[name] = v.edges
        if v.hidden:
            hidden[name] = v.hidden
    return edges, hidden


def _cycles(edges: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return out


def test_the_graph_is_read_correctly():
    edges, _ = _graph()
    assert "balance_env.robot_spec" in edges["balance_env.kinematics"]
    assert "balance_env.posture" in edges["balance_env.mjcf"]
    assert edges["balance_env.robot_spec"] <= {"balance_env.errors"}
    # agents/ is read as balance_env.agents, scripts by name; relative imports resolve
    assert {"balance_env.agents.sweep", "balance_env.agents.runs", "balance_env.config"} & edges[
        "balance_env.agents.train"] == {"balance_env.agents.sweep", "balance_env.agents.runs"}
    assert "balance_env.agents.train" in edges["script:train"]
    assert "balance_env.benchmark.cli" in edges["script:evaluate"]
    # a cycle and a function-level import are found where they exist
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    tree = ast.parse("def f():\n    from .sensors import measure, Measurement\n    import torch\n"
                     "    import balance_env.agents\n    import json\nclass C:\n    import ray.util\n"
                     "from . import pattern\nimport numpy\n")
    v = _Imports("balance_env.robot")
    v.visit(tree)
    assert v.hidden == [(2, "balance_env.sensors"), (4, "balance_env.agents"), (5, "json")]
    assert v.edges == {"balance_env.sensors", "balance_env.agents", "balance_env.pattern"}


def test_no_import_cycle():
    edges, _ = _graph()
    cycles = _cycles(edges)
    assert not cycles, "import cycles among: " + "; ".join(" ↔ ".join(c) for c in cycles)


def test_no_import_inside_a_function():
    _, hidden = _graph()
    lines = [f"{_where(m)}:{line} imports {t}" for m, found in sorted(hidden.items()) for line, t in found
             if (_where(m), t) not in PENDING]
    assert not lines, ("imports inside functions or classes (move them to the top; an optional heavy dependency "
                       "belongs in HEAVY, with its reason):\n" + "\n".join(lines))


def test_the_core_does_not_import_the_agents():
    edges, _ = _graph()
    core = [m for m in edges if m.startswith(ROOT) and not (m == RL or m.startswith(RL + "."))]
    assert len(core) > 30 and "balance_env.benchmark.runner" in core and "balance_env.policies" in core
    bad = [f"{m} imports {t}" for m in sorted(core) for t in sorted(edges[m]) if t == RL or t.startswith(RL + ".")]
    assert not bad, "the core imports the RL layer (use balance_env.policies):\n" + "\n".join(bad)


LIGHT = """
import json, sys
import balance_env.agents, balance_env.agents.policies, balance_env.agents.curves
import balance_env.benchmark.cli
print(json.dumps(sorted(m for m in ("torch", "stable_baselines3") if m in sys.modules)))
"""


def test_importing_the_agents_or_the_benchmark_imports_no_torch():
    proc = subprocess.run([sys.executable, "-c", LIGHT], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1]) == []
