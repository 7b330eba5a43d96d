"""The house's shape: stages that import downward only, no cycles, modules and functions short.

Read from the source with ``ast`` (nothing is imported): every ``import`` of a project
module, at module level or inside a function, is an edge; imports under
``typing.TYPE_CHECKING`` are not (they never run).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("symbolic", "codegen", "runtime")
#: The runtime's stages, lowest first; a stage imports only stages of a lower rank (and
#: itself). The command lines (``runtime/<command>.py``) sit on top of all of them.
RANKS = {
    "core": 0,
    "scenario": 1,
    "analysis": 2,
    "io": 3,
    "viz": 4,
    "studies": 4,
    "deploy": 4,
    "bench": 5,
    "command": 6,
}
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 80


def _modules(packages=PACKAGES) -> dict[str, Path]:
    out = {}
    for pkg in packages:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = path
    return out


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules ``path`` imports (``from pkg import mod`` counted as ``pkg.mod``)."""
    found: set[str] = set()

    def visit(node):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _type_checking(child):
                continue
            if isinstance(child, ast.Import):
                found.update(a.name for a in child.names)
            elif isinstance(child, ast.ImportFrom) and child.module and child.level == 0:
                for a in child.names:
                    sub = f"{child.module}.{a.name}"
                    found.add(sub if sub in modules else child.module)
            visit(child)

    visit(ast.parse(path.read_text()))
    return {m for m in found if m in modules}


def _stage(module: str) -> str | None:
    parts = module.split(".")
    if parts[0] != "runtime" or len(parts) == 1:
        return None
    return parts[1] if (ROOT / "runtime" / parts[1]).is_dir() else "command"


def test_every_runtime_module_is_in_a_stage_or_is_a_thin_command():
    """Top-level runtime modules are command lines: a ``main`` and little else."""
    for name, path in _modules(("runtime",)).items():
        stage = _stage(name)
        if stage is None:
            continue
        assert stage in RANKS, f"{path}: runtime/{stage}/ is not one of the stages {list(RANKS)}"
        if stage == "command" and name != "runtime.simulate":
            lines = [ln for ln in path.read_text().splitlines() if ln.strip()]
            assert len(lines) <= 8, f"{path}: a command module is a thin shim over its stage"
            assert "import main" in path.read_text(), path


def test_runtime_stages_import_downward_only():
    modules = _modules()
    upward = []
    for name, path in modules.items():
        stage = _stage(name)
        if stage is None:
            continue
        for target in _imports(path, modules):
            other = _stage(target)
            if other is None or other == stage:
                continue
            if RANKS[other] >= RANKS[stage]:
                upward.append(f"{path.relative_to(ROOT)} ({stage}) imports {target} ({other})")
    assert not upward, "\n".join(upward)


def test_the_packages_import_one_way():
    """``runtime`` reads ``generated/`` by file; ``codegen`` imports ``symbolic``; ``symbolic``
    imports neither."""
    modules = _modules()
    allowed = {"symbolic": {"symbolic"}, "codegen": {"codegen", "symbolic"}, "runtime": {"runtime"}}
    wrong = [
        f"{name} imports {t}"
        for name, path in modules.items()
        for t in _imports(path, modules)
        if t.split(".")[0] not in allowed[name.split(".")[0]]
    ]
    assert not wrong, "\n".join(wrong)


def test_no_import_cycle():
    """Modules, not packages: a package's ``__init__`` re-exporting its own modules is no
    cycle, so the edges into a package from inside it are left out."""
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        graph[name] = {
            t for t in _imports(path, modules) if not (name.startswith(t + ".") and t != name)
        }
    state: dict[str, int] = {}
    stack: list[str] = []

    def dfs(node):
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                cycle = stack[stack.index(nxt) :] + [nxt]
                pytest.fail("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                dfs(nxt)
        stack.pop()
        state[node] = 2

    for name in sorted(graph):
        if name not in state:
            dfs(name)


def _sources() -> list[Path]:
    return [
        p for pkg in (*PACKAGES, "tests", "examples") for p in sorted((ROOT / pkg).rglob("*.py"))
    ]


def test_no_module_over_500_lines():
    long = [
        f"{p.relative_to(ROOT)}: {n} lines"
        for p in _sources()
        if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES
    ]
    assert not long, "\n".join(long)


def test_no_function_over_80_lines():
    long = []
    for p in _sources():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{p.relative_to(ROOT)}:{node.lineno} {node.name}: {n} lines")
    assert not long, "\n".join(long)


#: A literal agent count: a loop over two, a default or comparison of a count with 2.
AGENT_COUNT = re.compile(
    r"range\(2\)|\b(n|n_agents|agents|count|n_cables)\s*(!=|==|:\s*int\s*=|=)\s*2\b"
)


def test_no_literal_agent_count_in_runtime_or_codegen():
    """Sizes come from the scenario, the manifest or a named constant (``PAPER_AGENTS``:
    the paper's bar hangs from two end-effectors), never from a bare 2."""
    hits = []
    for pkg in ("runtime", "codegen"):
        for path in sorted((ROOT / pkg).rglob("*")):
            if path.suffix not in (".py", ".c", ".h") or not path.is_file():
                continue
            for k, line in enumerate(path.read_text().splitlines(), 1):
                code = line.split("#", 1)[0] if path.suffix == ".py" else line
                if AGENT_COUNT.search(code):
                    hits.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_the_agent_count_pattern_catches_what_it_names():
    for bad in ("for i in range(2):", "def f(x, n_agents: int = 2):", "if count != 2:"):
        assert AGENT_COUNT.search(bad), bad
    for fine in ("range(n)", "count != PAPER_AGENTS", "x ** 2", "n_agents=len(plants)"):
        assert not AGENT_COUNT.search(fine), fine


#: A state, record or reference sliced by position: a numeric slice or index of a vector the
#: manifest lays out (coordinates, payload state, load pose, rows of them).
STATE_INDEX = re.compile(
    r"\b(x|q|q_dot|xp|x0|x_payload|x_agent|rows|pose|load_ref|xc|xs|x_next|levels|payload|load)"
    r"(\[[^]\[]*\])?\[([^]\[]*?(-?[0-9]+ *:|: *-?[0-9]+)[^]\[]*| *[1-9][0-9]* *)\]"
)


def test_no_state_index_literal_in_runtime_or_codegen():
    """States and references are sliced through the layouts (``symbolic/layout.py``, the
    manifest's ``layouts``; ``runtime.core.layout`` reads them), never by position."""
    hits = []
    for path in _code_files(("runtime", "codegen")):
        for k, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0] if path.suffix == ".py" else line
            if STATE_INDEX.search(code):
                hits.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not hits, "\n".join(hits)


def test_the_state_index_pattern_catches_what_it_names():
    for bad in ("x[0:9]", "rows[:, 10:13]", "pose[3]", "xp[6:10]", "q[:3]", "load_ref[3:5]"):
        assert STATE_INDEX.search(bad), bad
    for fine in ("x[layout.block('coordinates', 'position')]", "q[euler]", "x[n_agent * i :]"):
        assert not STATE_INDEX.search(fine), fine


def _code_files(packages) -> list[Path]:
    return [
        p
        for pkg in packages
        for p in sorted((ROOT / pkg).rglob("*"))
        if p.is_file() and p.suffix in (".py", ".c", ".h")
    ]
