"""The physics core and the laws are plain numpy: importing them loads no FMI package."""
import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
CORE = ["orbit_plant.attitude", "orbit_plant.electromagnetics", "orbit_plant.environment",
        "orbit_plant.dynamics", "orbit_plant.formation", "orbit_plant.compiled", "orbit_plant.errors",
        "orbit_plant.parameters", "emff_controller.kinematics", "emff_controller.conventional",
        "emff_controller.unloading", "dipole_allocator.allocation"]


def test_core_imports_no_fmi_package():
    code = (f"import sys; sys.path.insert(0, {str(SRC)!r}); import " + ", ".join(CORE) + "; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('pythonfmu', 'fmpy', 'fmi_adapter')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


# Each package may import only the packages of lower layers (and itself); the physics core none.
LAYERS = {"modelbase": 0, "orbit_plant": 0, "cosim": 1, "emff_controller": 1, "dipole_allocator": 1,
          "fmi_adapter": 1, "emff_fmus": 2, "emff_system": 3}
# The generic packages import no EMFF package, whatever their layer: of the project's, only these.
GENERIC = {"modelbase": set(), "cosim": {"modelbase"}}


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


def module_graph() -> dict[str, set[str]]:
    """Module → the project modules it imports at module level (``from x import y`` counts x.y when
    that is a module, else x)."""
    paths = {".".join(p.relative_to(SRC).with_suffix("").parts).removesuffix(".__init__"): p
             for p in SRC.rglob("*.py")}
    graph = {}
    for module, path in paths.items():
        package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
        targets = set()
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom):
                base = importlib.util.resolve_name("." * node.level + (node.module or ""), package)
                targets.update(f"{base}.{a.name}" if f"{base}.{a.name}" in paths else base for a in node.names)
        graph[module] = targets & paths.keys()
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle of ``graph`` as a list of modules, or None."""
    state: dict[str, str] = {}

    def visit(module, trail):
        if state.get(module) == "open":
            return trail[trail.index(module):] + [module]
        if state.get(module) == "done":
            return None
        state[module] = "open"
        for target in sorted(graph.get(module, ())):
            cycle = visit(target, trail + [module])
            if cycle:
                return cycle
        state[module] = "done"
        return None

    for module in sorted(graph):
        cycle = visit(module, [])
        if cycle:
            return cycle
    return None


def test_modules_import_no_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]   # the check can fail
    graph = module_graph()
    assert "orbit_plant.electromagnetics" in graph["orbit_plant.dynamics"]
    assert find_cycle(graph) is None
