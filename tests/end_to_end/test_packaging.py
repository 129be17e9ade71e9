"""One import name: the code is reached as ``redres.*`` only, never through the
checkout's folders, and its data files through ``importlib.resources``."""

import ast
import importlib.util
from importlib import resources
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = ("systems", "diagrams", "models", "experiments")


@pytest.mark.parametrize("name", FOLDERS)
def test_the_bare_folder_names_are_not_importable(name):
    """Neither the checkout nor the installed wheel puts ``systems`` (etc.) on sys.path."""
    assert importlib.util.find_spec(name) is None, (
        f"'{name}' is importable from {importlib.util.find_spec(name).origin}: run the suite "
        "as the README does (.venv/bin/pytest), which puts no checkout folder on sys.path"
    )


@pytest.mark.parametrize("name", FOLDERS)
def test_the_packages_are_the_repository_folders(name):
    spec = importlib.util.find_spec(f"redres.{name}")
    assert spec is not None and Path(spec.origin).parent.name == name


def _python_files():
    for folder in (*FOLDERS, "tests"):
        yield from sorted((ROOT / folder).rglob("*.py"))


def test_no_file_imports_a_bare_folder_name():
    offenders = []
    for path in _python_files():
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            if any(n.split(".")[0] in FOLDERS for n in names):
                offenders.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert offenders == []


def test_the_shipped_models_are_package_resources():
    files = {p.name for p in resources.files("redres.models").iterdir()}
    assert {"pr2_left_arm.urdf", "iiwa14_like.urdf", "iiwa14_like.yaml"} <= files
    from redres.diagrams.config import resolve_model_path

    assert resolve_model_path("pr2_left_arm.urdf").is_file()


#: The application: the command line and the experiments. The library never imports it.
APPLICATION = ("redres.experiments",)

_BLOCKED_RUN = """
import importlib.abc, sys

class Block(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if any(name == a or name.startswith(a + ".") for a in {application!r}):
            raise ImportError(f"application module {{name}} imported by the library")
        return None

sys.meta_path.insert(0, Block())
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.config import load_config
from redres.diagrams.run import simulate
import redres.diagrams, redres.models, redres.systems
import pkgutil, importlib
for package in (redres.systems, redres.models, redres.diagrams):
    for info in pkgutil.iter_modules(package.__path__, package.__name__ + "."):
        if info.name not in {application!r}:
            importlib.import_module(info.name)
config = load_config()
config.simulation.duration = 0.05
run = simulate(resolve_scenario(config))
assert run.complete and run.summary.solver.fallback_ticks == 0, run.summary
print("library ok", run.logs["position"].shape)
"""


def test_the_library_builds_and_simulates_without_the_application():
    """Every module of redres.systems, redres.models and redres.diagrams imports, and a
    tracing diagram is built and simulated, with every application module blocked."""
    import subprocess
    import sys

    code = _BLOCKED_RUN.format(application=APPLICATION)
    done = subprocess.run(
        [sys.executable, "-P", "-c", code], capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr[-3000:]
    assert "library ok" in done.stdout


#: Which of our packages each package may import: one way, experiments -> diagrams ->
#: systems -> models.
ALLOWED_IMPORTS = {
    "models": set(),
    "systems": {"models"},
    "diagrams": {"systems", "models"},
    "experiments": {"diagrams", "systems", "models"},
}


def _modules(root: Path) -> dict[str, Path]:
    """``redres.<folder>.<...>`` -> its file, for every module of the folders under ``root``."""
    modules = {}
    for folder in FOLDERS:
        for path in sorted((root / folder).rglob("*.py")):
            parts = [folder, *path.relative_to(root / folder).with_suffix("").parts]
            if parts[-1] == "__init__":
                parts.pop()
            modules[".".join(["redres", *parts])] = path
    return modules


def _resolve(name: str, modules) -> str | None:
    """The module ``name`` is, or is in (``a.b.C`` -> ``a.b``); None: not ours."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _imports(module: str, path: Path, modules) -> set[str]:
    """The modules of ours that ``module`` imports, at its top or inside functions:
    ``import a.b`` and ``from a import b`` (the module ``a.b`` where there is one, else
    ``a``), relative imports resolved."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, *([base] if base else [])])
            names = [
                f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base for a in node.names
            ]
        else:
            continue
        found |= {m for m in (_resolve(n, modules) for n in names) if m not in (None, module)}
    return found


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    """Every module of ours under ``root`` -> the modules of ours it imports."""
    modules = _modules(root)
    return {m: _imports(m, path, modules) for m, path in modules.items()}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The groups of modules that import each other, directly or through others (the
    strongly connected components of more than one module, Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def wrong_layers(graph: dict[str, set[str]]) -> list[str]:
    """Each import across our packages against ``ALLOWED_IMPORTS``."""
    wrong = []
    for module, imported in sorted(graph.items()):
        package = module.split(".")[1]
        for other in sorted(imported):
            if other.split(".")[1] not in ALLOWED_IMPORTS[package] | {package}:
                wrong.append(f"{module} imports {other}")
    return wrong


def test_no_module_imports_one_that_imports_it_back():
    """No cycle between any modules of any package, counting imports inside functions."""
    assert import_cycles(import_graph()) == []


def test_the_layers_import_one_way():
    """Nothing of the library (systems, diagrams, models) imports the application, every
    file counted; and below it, each package only the ones under it."""
    assert wrong_layers(import_graph()) == []


def test_the_checks_see_a_cycle_and_the_application_imported(tmp_path):
    """The two checks above on a tree made to break them: a cycle through an import inside
    a function (and a relative one), and a library module importing the application
    inside a function."""
    for folder in FOLDERS:
        (tmp_path / folder).mkdir()
    (tmp_path / "systems" / "a.py").write_text("def f():\n    from redres.systems import b\n")
    (tmp_path / "systems" / "b.py").write_text("from .c import X\n")
    (tmp_path / "systems" / "c.py").write_text("import redres.systems.a\nX = 1\n")
    (tmp_path / "diagrams" / "cli.py").write_text(
        "def main():\n    from redres.experiments.cli import main\n"
    )
    (tmp_path / "experiments" / "cli.py").write_text("from redres.diagrams.cli import main\n")
    graph = import_graph(tmp_path)
    assert import_cycles(graph) == [
        ["redres.diagrams.cli", "redres.experiments.cli"],
        ["redres.systems.a", "redres.systems.b", "redres.systems.c"],
    ]
    assert wrong_layers(graph) == ["redres.diagrams.cli imports redres.experiments.cli"]


def test_the_console_script_is_the_application_s():
    """``redres`` starts in the application, not in a library module that hands over."""
    import tomllib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts == {"redres": "redres.experiments.cli:main"}
