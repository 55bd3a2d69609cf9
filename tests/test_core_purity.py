"""The physics core and the laws are plain numpy: importing them loads no FMI package; the FMI
adapter loads no EMFF package; each package imports only lower layers; no module imports itself
back through others."""
import ast
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
CORE = ["modelbase.compiled", "modelbase.declared", "modelbase.errors", "orbit_plant.attitude",
        "orbit_plant.electromagnetics", "orbit_plant.environment", "orbit_plant.dynamics", "orbit_plant.errors",
        "orbit_plant.formation", "orbit_plant.formation_generators", "orbit_plant.parameters",
        "emff_controller.kinematics", "emff_controller.conventional", "emff_controller.unloading",
        "dipole_allocator.allocation"]


def test_core_imports_no_fmi_package():
    code = (f"import sys; sys.path.insert(0, {str(SRC)!r}); import " + ", ".join(CORE) + "; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('pythonfmu', 'fmpy', 'fmi_adapter')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


# Each package may import only the packages of lower layers (and itself); modelbase none.
LAYERS = {"modelbase": 0, "orbit_plant": 1, "fmi_adapter": 1, "cosim": 1, "emff_controller": 2,
          "dipole_allocator": 2, "emff_fmus": 3, "emff_system": 4}
# The generic packages import no EMFF package, whatever their layer: of the project's, only these.
GENERIC = {"modelbase": set(), "cosim": {"modelbase"}, "fmi_adapter": {"modelbase"}}


def project_imports(path: Path) -> set[str]:
    """Top-level project packages that the module at ``path`` imports (absolute imports)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else (
            [node.module] if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module else [])
        found.update(name.split(".")[0] for name in names if name.split(".")[0] in LAYERS)
    return found


def forbidden(package: str, imported: str) -> bool:
    """Whether ``package`` may not import the project package ``imported``."""
    if package in GENERIC:
        return imported not in GENERIC[package]
    return LAYERS[imported] >= LAYERS[package]


def test_packages_import_only_lower_layers():
    assert forbidden("cosim", "orbit_plant") and forbidden("cosim", "emff_system")   # the check can fail
    assert not forbidden("cosim", "modelbase")
    assert {p.name for p in SRC.iterdir() if p.is_dir() and any(p.glob("*.py"))} == set(LAYERS)
    upward = [f"{path.relative_to(SRC)} imports {package}"
              for path in sorted(SRC.rglob("*.py"))
              for package in project_imports(path)
              if package != path.relative_to(SRC).parts[0] and forbidden(path.relative_to(SRC).parts[0], package)]
    assert upward == []


def test_fmi_adapter_loads_no_emff_package():
    """The FMU adapter knows no EMFF variable: of the project's packages, importing it loads modelbase
    only. (Its imports inside functions are held by the layers: it shares layer 1 with orbit_plant.)"""
    modules = sorted(f"fmi_adapter.{p.stem}" for p in (SRC / "fmi_adapter").glob("*.py") if p.stem != "__init__")
    code = (f"import json, sys; sys.path.insert(0, {str(SRC)!r}); import " + ", ".join(modules) + "; "
            "print(json.dumps(sorted({m.split('.')[0] for m in sys.modules})))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert sorted(set(json.loads(result.stdout)) & set(LAYERS) - {"fmi_adapter", "modelbase"}) == []


def run_imports(tree: ast.Module):
    """The import statements a module runs: at module level and inside functions and classes (lazy
    imports), not those under ``if TYPE_CHECKING:`` (annotations only, never run)."""
    todo = [tree]
    while todo:
        node = todo.pop()
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, ast.If) and ast.unparse(node.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING"):
            todo += node.orelse
        else:
            todo += ast.iter_child_nodes(node)


def module_graph(src: Path) -> dict[str, set[str]]:
    """Module of ``src`` → the modules of ``src`` it imports (:func:`run_imports`; absolute and
    relative; ``from x import y`` counts x.y when that is a module, else x)."""
    paths = {".".join(p.relative_to(src).with_suffix("").parts).removesuffix(".__init__"): p
             for p in src.rglob("*.py")}
    graph = {}
    for module, path in paths.items():
        package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
        targets = set()
        for node in run_imports(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                targets.update(a.name for a in node.names)
            else:
                base = importlib.util.resolve_name("." * node.level + (node.module or ""), package)
                targets.update(f"{base}.{a.name}" if f"{base}.{a.name}" in paths else base for a in node.names)
        graph[module] = targets & paths.keys()
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The groups of modules of ``graph`` that import each other in a cycle (its strongly connected
    components of more than one module, or of one importing itself), each sorted (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    cycles = []

    def visit(module):
        index[module] = low[module] = len(index)
        stack.append(module)
        for target in sorted(graph.get(module, ())):
            if target not in index:
                visit(target)
                low[module] = min(low[module], low[target])
            elif target in stack:
                low[module] = min(low[module], index[target])
        if low[module] == index[module]:
            group = stack[stack.index(module):]
            del stack[stack.index(module):]
            if len(group) > 1 or module in graph.get(module, ()):
                cycles.append(sorted(group))

    for module in sorted(graph):
        if module not in index:
            visit(module)
    return sorted(cycles)


def test_the_module_graph_counts_lazy_and_relative_imports(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from . import b\n")
    (package / "b.py").write_text("def f():\n    from .c import g\n")
    (package / "c.py").write_text("import pkg.a\nfrom typing import TYPE_CHECKING\n\n"
                                  "if TYPE_CHECKING:\n    from .d import T\n")
    (package / "d.py").write_text("from pkg.c import T\n")
    graph = module_graph(tmp_path)
    assert graph == {"pkg": set(), "pkg.a": {"pkg.b"}, "pkg.b": {"pkg.c"}, "pkg.c": {"pkg.a"}, "pkg.d": {"pkg.c"}}
    assert import_cycles(graph) == [["pkg.a", "pkg.b", "pkg.c"]]
    assert import_cycles({"a": {"a"}, "b": {"c"}, "c": set()}) == [["a"]]


def test_modules_import_no_cycle():
    graph = module_graph(SRC)
    assert "orbit_plant.electromagnetics" in graph["orbit_plant.dynamics"]
    assert import_cycles(graph) == []
