"""Issue 11 §2: no import cycle in ``balance_env``, and no import of a ``balance_env``
module inside a function (where one would hide a cycle).

The package is read with ``ast``, not imported: every ``import`` / ``from … import`` of
a ``balance_env`` module anywhere in a module (top level, under ``if``/``try``, inside
functions and classes) is an edge of the module graph.  Optional third-party imports
inside functions (torch, matplotlib, …) are allowed and not edges.
"""

import ast
from pathlib import Path

import balance_env

PACKAGE = Path(balance_env.__file__).resolve().parent
ROOT = "balance_env"
#: Subpackages that need an optional extra (``rl``: torch, SB3): like any optional heavy
#: dependency they may be imported inside the function that needs them.
OPTIONAL = ("balance_env.agents",)


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).with_suffix("")
        parts = [ROOT, *rel.parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _is_package(name: str) -> bool:
    return MODULES[name].name == "__init__.py"


def _resolve(module: str, node: ast.ImportFrom | ast.Import) -> list[str]:
    """The package modules an import statement in ``module`` loads (explicitly named;
    a module not in the tree, e.g. an optional subpackage not yet there, by its name)."""
    if isinstance(node, ast.Import):
        return [n.name for n in node.names if n.name == ROOT or n.name.startswith(ROOT + ".")]
    if node.level:
        base = module.split(".") if _is_package(module) else module.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if not (target == ROOT or target.startswith(ROOT + ".")):
        return []
    out = []
    for alias in node.names:  # ``from pkg import submodule`` loads the submodule
        sub = f"{target}.{alias.name}"
        out.append(sub if sub in MODULES else target)
    return out


class _Imports(ast.NodeVisitor):
    def __init__(self, module: str):
        self.module = module
        self.top: set[str] = set()
        self.in_function: list[tuple[int, str]] = []
        self._depth = 0

    def _function(self, node):
        self._depth += 1
        self.generic_visit(node)
        self._depth -= 1

    visit_FunctionDef = visit_AsyncFunctionDef = visit_Lambda = _function

    def _import(self, node):
        for target in sorted(set(_resolve(self.module, node))):
            if target == self.module:
                continue
            self.top.add(target)
            optional = any(target == o or target.startswith(o + ".") for o in OPTIONAL)
            if self._depth and not optional:
                self.in_function.append((node.lineno, target))

    visit_Import = visit_ImportFrom = _import


def _graph() -> tuple[dict[str, set[str]], dict[str, list[tuple[int, str]]]]:
    edges, hidden = {}, {}
    for name, path in MODULES.items():
        v = _Imports(name)
        v.visit(ast.parse(path.read_text(), filename=str(path)))
        edges[name] = v.top
        if v.in_function:
            hidden[name] = v.in_function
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
    # a cycle and a function-level import are found where they exist
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    tree = ast.parse("def f():\n    from .sensors import measure, Measurement\n    import torch\n"
                     "    import balance_env.agents\nfrom . import pattern\n")
    v = _Imports("balance_env.robot")
    v.visit(tree)
    assert v.in_function == [(2, "balance_env.sensors")]
    assert v.top == {"balance_env.sensors", "balance_env.agents", "balance_env.pattern"}


def test_no_import_cycle():
    edges, _ = _graph()
    cycles = _cycles(edges)
    assert not cycles, "import cycles among: " + "; ".join(" ↔ ".join(c) for c in cycles)


def test_no_function_level_import_of_a_package_module():
    _, hidden = _graph()
    lines = [f"{m}:{line} imports {t}" for m, found in sorted(hidden.items()) for line, t in found]
    assert not lines, "imports inside functions:\n" + "\n".join(lines)
