"""Every module of the packages imports on its own, in a fresh interpreter, and no module imports a
module that imports it back.

A module that works only when another happens to be imported first (an import circle resolved by
import order: `motor_models.arm_drives` <-> `motor_models.presets` raised ImportError in a fresh
interpreter) passes every test that imports its partner first, so each module gets an interpreter
of its own here. To keep that cheap, one child process imports the third-party libraries the
project builds on (numpy, scipy, python-control, matplotlib, ... : seconds on this machine class)
and then forks once per module: each fork starts with none of the project's modules loaded, which
is what "on its own" means for them, and pays only for its own module.

A circle can also hide behind an import inside a function (it only fails when that function runs
first), so a static check walks every module's imports, module-level, inside functions and under
TYPE_CHECKING alike, resolves relative ones, and names each strongly connected component of the
graph: modules that reach each other through imports.
"""

from __future__ import annotations

import ast
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("host", "motor_models", "sim_device")

# Imported before the forks: libraries only, never a module of PACKAGES.
THIRD_PARTY = ("numpy", "scipy.linalg", "scipy.signal", "scipy.integrate", "scipy.optimize",
               "control", "matplotlib", "matplotlib.pyplot", "serial", "can", "canopen")

ZYGOTE = r"""
import importlib, os, sys, traceback
for lib in sys.argv[1].split(","):
    importlib.import_module(lib)
assert not any(m.split(".")[0] in ("host", "motor_models", "sim_device") for m in sys.modules)
failed = []
for name in sys.argv[2:]:
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:
        os.close(r)
        try:
            importlib.import_module(name)
            status = 0
        except BaseException:
            os.write(w, traceback.format_exc(limit=4).encode())
            status = 1
        os._exit(status)
    os.close(w)
    with os.fdopen(r, "rb") as pipe:
        err = pipe.read().decode(errors="replace")
    _, status = os.waitpid(pid, 0)
    if status:
        failed.append(f"--- import {name}\n{err}")
sys.stdout.write("\n".join(failed))
"""


def _module_files(root: Path = ROOT, packages=PACKAGES) -> dict[str, Path]:
    """Module name -> file of every .py module of the packages under root."""
    files = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            rel = path.relative_to(root).with_suffix("")
            parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
            files[".".join(parts)] = path
    return files


def _modules() -> list[str]:
    # running __main__ is its import: `python -m host` starts the CLI
    return [name for name in _module_files() if not name.endswith(".__main__")]


def _imported(module: str, is_package: bool, node: ast.AST, known) -> set[str]:
    """The modules of `known` one import statement names (from X import Y: X.Y when it is a
    module, else X)."""
    if isinstance(node, ast.Import):
        names = [alias.name for alias in node.names]
    else:
        base = node.module or ""
        if node.level:  # relative: from the module's package, one level up per extra dot
            package = module.split(".") if is_package else module.split(".")[:-1]
            package = package[: len(package) - node.level + 1]
            base = ".".join(package + ([base] if base else []))
        names = [f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                 for alias in node.names]
    found = set()
    for name in names:
        while name and name not in known:  # import a.b.c where only a.b is ours
            name = name.rpartition(".")[0]
        if name:
            found.add(name)
    return found


def import_graph(root: Path = ROOT, packages=PACKAGES) -> dict[str, dict[str, int]]:
    """module -> {module it imports: line of the first such import}, for every import statement
    anywhere in the module's file."""
    files = _module_files(root, packages)
    graph: dict[str, dict[str, int]] = {}
    for module, path in files.items():
        edges = graph.setdefault(module, {})
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                for target in _imported(module, path.name == "__init__.py", node, files):
                    edges.setdefault(target, node.lineno)
    return graph


def import_circles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """The strongly connected components with a circle in them (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    circles = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1 or v in graph.get(v, ()):
                circles.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(circles)


def _describe(graph, component: list[str]) -> str:
    inside = set(component)
    edges = [f"    {a}:{line} imports {b}" for a in component
             for b, line in sorted(graph[a].items()) if b in inside]
    return f"circle of {len(component)}: {', '.join(component)}\n" + "\n".join(edges)


def test_the_module_list_covers_every_package():
    names = _modules()
    assert {"host", "motor_models", "sim_device", "motor_models.presets.maxon"} <= set(names)
    assert len(names) > 60


def test_no_module_imports_a_module_that_imports_it_back():
    graph = import_graph()
    circles = import_circles(graph)
    assert not circles, "\n".join(_describe(graph, c) for c in circles)


def test_the_circle_check_sees_imports_in_functions_and_relative_ones(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    for name, text in {
        "__init__.py": "from pkg.a import f\n",  # a package re-exporting is no circle
        "a.py": "import os\n\n\ndef f():\n    from . import b\n",
        "b.py": "from .sub.c import g\n",
        "sub/__init__.py": "",
        "sub/c.py": "from ..a import f\nimport pkg.d\n",
        "d.py": "import pkg.sub\n",
    }.items():
        (pkg / name).write_text(text)
    graph = import_graph(tmp_path, ("pkg",))
    assert graph["pkg.sub.c"] == {"pkg.a": 1, "pkg.d": 2}
    assert import_circles(graph) == [["pkg.a", "pkg.b", "pkg.sub.c"]]
    assert "pkg.a:5 imports pkg.b" in _describe(graph, ["pkg.a", "pkg.b", "pkg.sub.c"])


def test_every_module_imports_in_a_fresh_interpreter():
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MPLBACKEND": "Agg"}
    out = subprocess.run(
        [sys.executable, "-c", ZYGOTE, ",".join(THIRD_PARTY), *_modules()],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300,
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout == "", out.stdout


# What `hilbridge ping` must not load: python-control and scipy (the tuner's, a second and more to
# import), matplotlib, the CAN stack (a serial port never needs it) and the emulator.
PING_NEVER_IMPORTS = ("control", "scipy", "matplotlib", "can", "canopen", "sim_device")

PING = r"""
import sys
from host.cli import main
status = main(["ping", "--port", sys.argv[1]])
print(" ".join(sorted({m.split(".")[0] for m in sys.modules})))
sys.exit(status)
"""


def test_ping_imports_only_its_own_command(tmp_path):
    """The command registry imports a command's module only when it runs: `hilbridge ping` (here
    refused, exit 1: the port does not exist) loads none of the heavy libraries."""
    out = subprocess.run([sys.executable, "-c", PING, str(tmp_path / "no-such-tty")], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 1 and "does not exist" in out.stderr, out.stderr
    loaded = set(out.stdout.split())
    assert "host" in loaded and not loaded & set(PING_NEVER_IMPORTS), loaded & set(
        PING_NEVER_IMPORTS)
