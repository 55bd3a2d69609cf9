#!/usr/bin/env python3
"""Build the project's FMUs into fmus/, complete their model descriptions and validate them;
then write the SSP systems into ssp/ and the whole-system scenario FMUs (fmus/Maintenance.fmu, …)
that run them: for the paper's five satellites its three cases, for a generated formation of n
satellites (--formation, docs/formations.md) the maintenance and reconfiguration cases on it.

Examples:
    python build.py                          # everything, for the paper's five satellites
    python build.py --satellites 8 --formation lattice --dest /tmp/f8 --ssp-dest /tmp/s8
    python build.py --satellites 3 --rw-count 1 --dest /tmp/fmus --ssp-dest /tmp/ssp3
    python build.py --frequencies pairs --dest /tmp/fmus_pairs --ssp-dest /tmp/ssp_pairs
    python build.py --only OrbitPlant
"""
from __future__ import annotations

import argparse
import ast
import atexit
import hashlib
import importlib
import itertools
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

ROOT = Path(__file__).resolve().parent
SRC = ROOT / "src"
sys.path.insert(0, str(SRC))

from modelbase.errors import ModelInputError  # noqa: E402
from orbit_plant.formation import PAPER_SATELLITES  # noqa: E402
from orbit_plant.formation_generators import DEFAULT_SPACING, GENERATORS, default_generator  # noqa: E402
from orbit_plant.multiplexing import ONE, Multiplexing  # noqa: E402


@dataclass(frozen=True)
class Component:
    """One FMU: its pythonfmu script (relative to src/), extra build configuration and files (the
    system FMUs' SSP), and whether it supports FMU state. It ships the project packages the
    script imports, transitively (:func:`packages_of`)."""

    name: str
    script: str
    config: tuple = ()
    files: tuple[str, ...] = ()
    state: bool = True


INNER_SUFFIX = "_pythonfmu.so"  # pythonfmu's own binary, loaded by the shim
PROJECT_PACKAGES = tuple(sorted(p.name for p in SRC.iterdir() if p.is_dir() and any(p.glob("*.py"))))
PROJECT_IMPORT = re.compile(rf"^(\s*)from ({'|'.join(PROJECT_PACKAGES)})([.\s])", re.M)
BARE_IMPORT = re.compile(rf"^\s*import ({'|'.join(PROJECT_PACKAGES)})\b", re.M)


def script_of(model: str) -> str:
    """The adapter of an FMU model: ``OrbitPlant`` → ``emff_fmus/orbit_plant_fmu.py``."""
    return f"emff_fmus/{re.sub(r'(?<!^)(?=[A-Z])', '_', model).lower()}_fmu.py"


def components() -> list[Component]:
    """The FMUs of every model the systems of :mod:`emff_system.systems` use."""
    from emff_system.systems import models

    result = []
    for model in models():
        if not (SRC / script_of(model)).is_file():
            raise SystemExit(f"build.py: FMU model {model} (emff_system/systems.py) has no adapter "
                             f"src/{script_of(model)}")
        result.append(Component(model, script_of(model)))
    return result


def scenario_components(ssp_dir: Path, formation=None) -> list[Component]:
    """The whole-system FMUs of every system's ``scenario_fmus`` (:mod:`emff_system.systems`) whose
    SSP ``ssp_dir`` holds for ``formation`` and whose scenario it has (a
    :class:`~emff_system.scenarios.FormationSpec`, None: the paper's); they support FMU state when
    all their components do (the master saves and restores theirs)."""
    from emff_system.archives import PAPER_ONLY, scenarios_for
    from emff_system.systems import SYSTEMS

    cases, result = scenarios_for(formation), []
    stateful = {c.name: c.state for c in components()}
    for system in SYSTEMS.values():
        if formation is not None and system.name in PAPER_ONLY:
            continue
        for name, scenario in system.scenario_fmus.items():
            if scenario not in cases:
                continue
            case = cases[scenario]
            config = {"model_name": name, "ssp": f"{system.name}.ssp", "scenario": scenario,
                      "step_size": case.step_size, "stop_time": case.stop_time,
                      "unloader": "unloader" in system.instances, "title": f"{case.title}; {system.title}"}
            result.append(Component(name, "emff_system/system_fmu.py", config=tuple(config.items()),
                                    files=(str(ssp_dir / f"{system.name}.ssp"),),
                                    state=all(stateful[model] for model in system.instances.values())))
    return result


def _imported_modules(path: Path) -> list[Path]:
    """The project modules (files under src/) that the module ``path`` (under src/) imports,
    anywhere in it."""
    package = path.relative_to(SRC).parent.parts
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if not isinstance(node, ast.ImportFrom):   # bare project imports are refused (:func:`vendored`)
            continue
        parts = (list(package[:len(package) - node.level + 1]) if node.level else []) + \
            (node.module.split(".") if node.module else [])
        if not parts or parts[0] not in PROJECT_PACKAGES:
            continue
        base = SRC.joinpath(*parts)
        candidates = [base.with_suffix(".py"), base / "__init__.py"] + [base / f"{a.name}.py" for a in node.names]
        found += [c for c in candidates if c.is_file()]
    return found


def packages_of(script: Path) -> tuple[str, ...]:
    """The project packages holding the modules ``script`` imports, transitively."""
    seen, todo = set(), [script]
    while todo:
        path = todo.pop()
        if path not in seen:
            seen.add(path)
            todo += _imported_modules(path)
    return tuple(sorted({p.relative_to(SRC).parts[0] for p in seen}))


RUNTIME_PACKAGES = ("numpy", "numba", "llvmlite", "scipy", "threadpoolctl", "pythonfmu")  # every FMU
FMPY_IMPORT = re.compile(rb"^\s*(from|import) fmpy\b", re.M)   # the scenario FMUs' master also needs fmpy


SHIM_SOURCES = ("shim_fmi2.c", "shim_runtime.c", "shim_table.c")   # in src/fmi_adapter; see their headers


def compile_shim(model_identifier: str, out: Path) -> None:
    """Compile the shim (:data:`SHIM_SOURCES`) into the library ``out`` against this interpreter's
    headers, with ``shim_spec.h`` generated into a temporary folder
    (:func:`fmi_adapter.shim_table.spec_header`: the FMI 2.0 state machine of
    src/modelbase/fmi2_states.py, the serialized FMU state's header)."""
    import fmpy
    from fmi_adapter import shim_table

    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        raise SystemExit("build.py: the FMUs need a Python built with --enable-shared (libpython), "
                         "as Debian's and pyenv's defaults are")
    headers = Path(fmpy.__file__).parent / "c-code"
    with tempfile.TemporaryDirectory(prefix="emff_shim_spec_") as generated:
        (Path(generated) / shim_table.SPEC_HEADER).write_text(shim_table.spec_header())
        # hidden: only the fmi2 functions are exported (each FMU's shim keeps its own tables and pool)
        command = [os.environ.get("CC", "cc"), "-shared", "-fPIC", "-O2", "-Wall", "-fvisibility=hidden",
                   f"-I{generated}", f"-I{headers}", f"-I{sysconfig.get_paths()['include']}",
                   f'-DSHIM_INNER="{model_identifier}{INNER_SUFFIX}"',
                   *(str(SRC / "fmi_adapter" / name) for name in SHIM_SOURCES), "-o", str(out), "-ldl", "-lpthread"]
        subprocess.run(command, check=True)


def requirements(needs_fmpy: bool) -> str:
    """resources/requirements.txt: the packages at this build's versions, and the two header lines
    the runtime check reads (:mod:`fmi_adapter.runtime`)."""
    from importlib.metadata import version

    names = RUNTIME_PACKAGES + (("fmpy",) if needs_fmpy else ())
    return (f"# The Python packages this FMU was built and tested with: pip install -r requirements.txt\n"
            f"# into a CPython {sys.version_info[0]}.{sys.version_info[1]} with a shared libpython. At run time "
            f"the same major.minor of each\n# is accepted; these exact versions reproduce the build's results.\n"
            f"# python: {sys.version_info[0]}.{sys.version_info[1]}\n# build-python: {sys.executable}\n"
            + "".join(f"{name}=={version(name)}\n" for name in names))


def install_shim(fmu: Path, model_identifier: str) -> None:
    """Put the shim in front of pythonfmu's linux64 binary inside the FMU archive, add the runtime
    check and requirements.txt to its resources and drop pythonfmu's other platforms' binaries
    (built without the shim and never run)."""
    binary = f"binaries/linux64/{model_identifier}.so"
    with tempfile.TemporaryDirectory(prefix="emff_shim_") as tmp:
        shim = Path(tmp) / "shim.so"
        compile_shim(model_identifier, shim)
        rebuilt = Path(tmp) / fmu.name
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as dst:
            needs_fmpy = False
            for item in src.infolist():
                data = src.read(item)
                if item.filename.startswith("binaries/") and not item.filename.startswith("binaries/linux64/"):
                    continue
                needs_fmpy |= item.filename.startswith("resources/") and item.filename.endswith(".py") \
                    and bool(FMPY_IMPORT.search(data))
                if item.filename == binary:
                    dst.writestr(binary.replace(".so", f"{INNER_SUFFIX}"), data)
                    dst.write(shim, binary)
                else:
                    dst.writestr(item, data)
            dst.write(SRC / "fmi_adapter" / "runtime.py", "resources/emff_runtime.py")
            dst.writestr("resources/requirements.txt", requirements(needs_fmpy))
        shutil.move(rebuilt, fmu)


def namespace() -> str:
    """``emff_<12 hex digits>``, a digest of the project's Python sources: the package the FMUs ship
    them in, so that FMUs built from different versions of the project can share one interpreter
    (one ``sys.modules``) without colliding, while FMUs of one build share their modules."""
    digest = hashlib.sha256()
    for path in sorted(SRC.rglob("*.py")):
        if "__pycache__" not in path.parts:
            digest.update(path.relative_to(SRC).as_posix().encode() + b"\0" + path.read_bytes())
    return f"emff_{digest.hexdigest()[:12]}"


def vendored(source: Path, ns: str) -> str:
    """The Python source with the project's absolute imports moved into the package ``ns``."""
    text = source.read_text()
    if BARE_IMPORT.search(text):
        raise SystemExit(f"build.py: {source}: use 'from <package> import …' for project packages")
    return PROJECT_IMPORT.sub(rf"\1from {ns}.\2\3", text)


_STAGED: dict[str, Path] = {}   # namespace → its staged package, in this process


def stage(ns: str) -> Path:
    """Copy all project packages into ``<temporary>/ns`` with their imports rewritten, and put that
    folder on sys.path (pythonfmu imports the scripts while building); returns ``<temporary>/ns``.
    Without ``__init__.py`` files they are namespace packages (PEP 420): their ``__path__`` follows
    sys.path, so a build's FMUs, each shipping some of the packages in its own resources folder
    (which pythonfmu puts on sys.path), complete each other in one process, and a module not yet
    imported is found in any live FMU's folder. Once per process and namespace (the package stays
    imported, so its folder stays until exit)."""
    if ns in _STAGED:
        return _STAGED[ns]
    into = Path(tempfile.mkdtemp(prefix="emff_staging_"))
    atexit.register(shutil.rmtree, into, True)
    package = _STAGED[ns] = into / ns
    package.mkdir()
    for source in SRC.rglob("*.py"):
        if ("__pycache__" not in source.parts and source.relative_to(SRC).parts[0] in PROJECT_PACKAGES
                and source.name != "__init__.py"):
            target = package / source.relative_to(SRC)
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_text(vendored(source, ns))
    sys.path.insert(0, str(into))
    return package


def build_component(component: Component, dest: Path, config: dict, staged: Path) -> Path:
    """Build one FMU with pythonfmu from the staged sources (``staged``: the build's package, see
    :func:`stage`); it ships the component's packages only. The script gets the module name
    ``<ns>_<script>``, unique to the build. The completed model description comes from the slave."""
    from fmi_adapter.build_config import FILE_NAME
    from pythonfmu import FmuBuilder

    ns = staged.name
    with tempfile.TemporaryDirectory(prefix="emff_build_") as tmp:
        shipped = Path(tmp) / ns
        shipped.mkdir()
        for name in packages_of(SRC / component.script):
            shutil.copytree(staged / name, shipped / name, ignore=shutil.ignore_patterns("__pycache__"))
        script = staged.parent / f"{ns}_{Path(component.script).stem}.py"
        script.write_text(vendored(SRC / component.script, ns))
        config_file = Path(tmp) / FILE_NAME
        config_file.write_text(json.dumps({**config, **dict(component.config)}, indent=2))
        files = [shipped, config_file] + [Path(f) for f in component.files]
        # pythonfmu names the FMU after the slave's modelName, which the system FMUs take from the config
        fmu = Path(FmuBuilder.build_FMU(script, dest=dest / f"{component.name}.fmu",
                                        project_files=files, canGetAndSetFMUstate=component.state,
                                        canSerializeFMUstate=component.state))
    install_shim(fmu, component.name)
    describe(fmu)
    return fmu


def project_version() -> str:
    """The project's version, from its one home, pyproject.toml."""
    return re.search(r'(?m)^version = "([^"]+)"$', (ROOT / "pyproject.toml").read_text())[1]


def describe(fmu: Path) -> None:
    """Complete what the FMU says about itself: the tool and version that made it in its model
    description (pythonfmu names only itself), and ``documentation/index.html`` generated from its
    page in docs/ and its final model description (:func:`emff_system.docs.fmu_documentation`)."""
    from emff_system.docs import fmu_documentation
    from fmi_adapter import shim_table
    from pythonfmu import __version__ as pythonfmu_version

    with tempfile.TemporaryDirectory(prefix="emff_describe_") as tmp:
        rebuilt = Path(tmp) / fmu.name
        with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(rebuilt, "w", zipfile.ZIP_DEFLATED) as dst:
            for item in src.infolist():
                data = src.read(item)
                if item.filename == "modelDescription.xml":
                    root = ElementTree.fromstring(data)
                    root.set("generationTool", f"EMFF-FMI {project_version()} (pythonfmu {pythonfmu_version})")
                    root.set("version", project_version())
                    data = ElementTree.tostring(root, encoding="UTF-8", xml_declaration=True)
                    dst.writestr(f"resources/{shim_table.FILE_NAME}", shim_table.variable_table(data))
                dst.writestr(item, data)
        with zipfile.ZipFile(rebuilt, "a", zipfile.ZIP_DEFLATED) as dst:
            dst.writestr("documentation/index.html", fmu_documentation(rebuilt))
        shutil.move(rebuilt, fmu)


def exercise_kernels(folder: str, prefix: str) -> None:
    """Run the compiled loops of the project's packages, named ``<prefix><package>…`` (prefix ""
    for the project's own, ``emff_<hash>.`` for a build's FMUs) as the FMUs and the command line do,
    so that numba compiles them into the kernel cache (:mod:`modelbase.compiled`): two steps (a
    cold and a warm allocation) of the in-process loop (:mod:`emff_system.reference_loop`) of every
    scenario FMU's system and scenario, the near-field model's, the allocator's separation check, the
    plant's initial MRP switch and the summary's attitude matrices. (The instantaneous EM model runs
    the same loops with other values.) ``folder`` (holding the packages) goes first on sys.path."""
    sys.path.insert(0, folder)
    loop = importlib.import_module(f"{prefix}emff_system.reference_loop")
    cases = importlib.import_module(f"{prefix}emff_system.scenarios").scenarios()
    for system in loop.SYSTEMS.values():
        for scenario in system.scenario_fmus.values():
            for _ in itertools.islice(loop.steps(cases[scenario], system), 2):
                pass
    for _ in itertools.islice(loop.steps(cases["reconfiguration"], loop.SYSTEMS["EmffProposed"], em_model=2), 2):
        pass   # the near-field model's own loops
    importlib.import_module(f"{prefix}orbit_plant.electromagnetics").check_separation(cases["maintenance"].targets, 1e-6)
    attitude, sigma0 = importlib.import_module(f"{prefix}orbit_plant.attitude"), cases["reconfiguration"].sigma0
    attitude.mrp_shadow(sigma0)     # the plant's initial state
    attitude.dcm_from_mrp(sigma0)   # the run summary's wheel shares (emff_system.metrics)


def warm_up(staged: Path) -> None:
    """Fill the kernel cache so that a first simulation does not compile: :func:`exercise_kernels`
    in two fresh processes at once, on the FMUs' package ``staged`` and on the project's own (the
    command line's in-process code), whose loops have other module names and so their own entries.
    A process that compiles says so (one line)."""
    runs = [subprocess.Popen([sys.executable, "-c", f"import build; build.exercise_kernels({folder!r}, {prefix!r})"],
                             cwd=ROOT)
            for folder, prefix in ((str(staged.parent), f"{staged.name}."), (str(SRC), ""))]
    if any(run.wait() for run in runs):
        raise SystemExit("build.py: running the compiled loops failed (above)")


def validate(fmu: Path) -> bool:
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    print(f"{fmu}: {'ok' if not problems else f'{len(problems)} problem(s)'}", flush=True)
    for problem in problems:
        print(f"  {problem}")
    return not problems


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--satellites", type=int, default=PAPER_SATELLITES,
                        help=f"number of satellites n, 2 or more (default {PAPER_SATELLITES})")
    parser.add_argument("--formation", choices=GENERATORS, default=None,
                        help=f"the formation the SSPs' scenarios fly (docs/formations.md): paper (n = "
                             f"{PAPER_SATELLITES} only, the paper's three cases), or maintenance and "
                             f"reconfiguration on a generated one (default: paper for n = {PAPER_SATELLITES}, "
                             f"else {default_generator(0)})")
    parser.add_argument("--spacing", type=float, default=None, metavar="M",
                        help=f"nearest-neighbour distance of a generated formation in m, the cloud's smallest "
                             f"(default {DEFAULT_SPACING:g})")
    parser.add_argument("--seed", type=int, default=None, help="the cloud's random seed (default 0)")
    parser.add_argument("--rw-count", type=int, default=None,
                        help="number of wheel-carrying satellites 1..n (default n): the FMUs' default and, on a "
                             "generated formation, the scenarios' (the paper's cases keep their own: 5, 3, 5); "
                             "a parameter of the FMUs, so it can also be changed at run time")
    parser.add_argument("--dest", type=Path, default=ROOT / "fmus", help="output folder (default fmus/)")
    fmus = components()
    parser.add_argument("--only", action="append", choices=[c.name for c in fmus],
                        help="build only this component FMU (repeatable; no SSPs, no scenario FMUs)")
    parser.add_argument("--ssp-dest", type=Path, default=ROOT / "ssp", help="SSP output folder (default ssp/)")
    parser.add_argument("--no-scenarios", action="store_true", help="skip the whole-system scenario FMUs")
    parser.add_argument("--frequencies", default=ONE, metavar="ASSIGNMENT",
                        help="AC frequency multiplexing of the plant and the allocator: 'one' (default, one "
                             "frequency), 'pairs' (one per pair of satellites) or 'groups:G' (G groups, one "
                             "frequency per pair of groups); adds the inputs and outputs mu_sin_<q>, mu_cos_<q> "
                             "of frequencies q = 2..K (no scenario FMUs)")
    args = parser.parse_args(argv)
    n = args.satellites
    rw_count = n if args.rw_count is None else args.rw_count
    if n < 2:
        parser.error(f"--satellites must be at least 2, got {n}")
    if not 1 <= rw_count <= n:
        parser.error(f"--rw-count must lie in 1..{n}, got {rw_count}")
    try:
        frequencies = Multiplexing.parse(args.frequencies, n).frequencies
    except ModelInputError as error:
        parser.error(f"--frequencies: {error}")
    formation = formation_of_args(parser, args)
    config = {"satellites": n, "rw_count": rw_count}
    if args.frequencies != ONE:   # (the default build's configuration, and so its FMUs, stay as they were)
        config["frequencies"] = args.frequencies
    began = time.perf_counter()
    staged = stage(namespace())
    say("running the compiled kernels once, in two processes, so that no simulation compiles them "
        "(a few s; about 2.5 min when numba compiles them, once per version of the sources)")
    warm_up(staged)
    say(f"kernels ready ({time.perf_counter() - began:.0f} s)")

    args.dest.mkdir(parents=True, exist_ok=True)
    ok = True
    chosen = [component for component in fmus if not args.only or component.name in args.only]
    say(f"building {len(chosen)} FMU(s) into {args.dest}")
    for component in chosen:
        ok &= validate(build_component(component, args.dest, config, staged))
    if not args.only:
        ok &= write_systems(args, formation, frequencies, config, staged)
    return done(ok, began)


def formation_of_args(parser: argparse.ArgumentParser, args: argparse.Namespace):
    """The :class:`~emff_system.scenarios.FormationSpec` of ``--formation`` … (None: the paper's),
    generated once here so that a request it cannot meet stops the build before it starts."""
    from emff_system.scenarios import FormationSpec

    n = args.satellites
    generator = args.formation or default_generator(n)
    if generator == "paper":
        if n != PAPER_SATELLITES:
            parser.error(f"--formation paper: the paper's formation has {PAPER_SATELLITES} satellites, not {n}")
        if args.spacing is not None or args.seed is not None:
            generated = " or ".join(g for g in GENERATORS if g != "paper")
            parser.error(f"the paper's formation (the default for {PAPER_SATELLITES} satellites) has its own spacing "
                         f"and no randomness: --spacing and --seed need --formation {generated}")
        return None
    if args.seed is not None and generator != "cloud":
        parser.error(f"--seed is the cloud's; --formation {generator} has no randomness")
    formation = FormationSpec(generator, n, args.spacing, args.seed, args.rw_count)
    try:
        formation.targets()
    except ModelInputError as exc:
        parser.error(str(exc))
    return formation


def write_systems(args: argparse.Namespace, formation, frequencies: int, config: dict, staged: Path) -> bool:
    """Write the SSPs into ``--ssp-dest`` and, unless ``--no-scenarios`` or for more than one AC
    frequency, build their scenario FMUs into ``--dest``, for the paper's formation or ``formation``;
    whether all are valid."""
    from cosim.ssp.write import validate_ssp
    from emff_system.archives import PAPER_ONLY, write_all

    ok = True
    what = "the paper's formation" if formation is None else formation.label
    say(f"writing the SSPs for {what} into {args.ssp_dest}")
    if formation is not None:
        say(f"scenarios maintenance and reconfiguration; the unloading case ({', '.join(PAPER_ONLY)}, Unloading.fmu, "
            f"UnloadingOff.fmu) is the paper's alone, built for its {PAPER_SATELLITES} satellites without --formation")
    for path in write_all(args.dest, args.ssp_dest, formation, frequencies):
        problems = validate_ssp(path)
        print(f"{path}: {'ok' if not problems else problems}")
        ok &= not problems
    stale = [args.ssp_dest / f"{name}.ssp" for name in PAPER_ONLY if formation is not None]
    for path in filter(Path.is_file, stale):
        print(f"note: {path} is left from another build (the paper's formation)")
    if frequencies > 1:
        print(f"no scenario FMUs: they run one AC frequency (this build has {frequencies})")
    elif not args.no_scenarios:
        scenario_fmus = scenario_components(args.ssp_dest, formation)
        say(f"building {len(scenario_fmus)} scenario FMU(s) into {args.dest}")
        for component in scenario_fmus:
            ok &= validate(build_component(component, args.dest, config, staged))
    return ok


def say(message: str) -> None:
    """One line of what the build is doing, before it does it."""
    print(f"build.py: {message}", flush=True)


def done(ok: bool, began: float) -> int:
    say(f"{'done' if ok else 'FAILED (problems above)'} in {time.perf_counter() - began:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
