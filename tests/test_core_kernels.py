"""Core tier: the compiled loops' cache (modelbase.compiled) is keyed by module name and content,
not by path, so an FMU's freshly extracted copy of the packages reuses the code compiled by an
earlier process; a compiled module's key covers the compiled modules it imports; a process that
compiles says so in one line; a cache folder that cannot be written falls back to a per-user
temporary folder with a one-line warning."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import build

SRC = Path(__file__).resolve().parents[1] / "src"
COMPILED = SRC / "modelbase" / "compiled.py"
EM_MODULES = ("modelbase/compiled.py", "modelbase/errors.py", "modelbase/names.py", "orbit_plant/electromagnetics.py",
              "orbit_plant/errors.py")

PROBE = """
import importlib, json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
module = importlib.import_module(sys.argv[2])
function = getattr(module, sys.argv[3])
value = function(np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [10.0, 0.0, 0.0]]))
stats = function.stats
print(json.dumps({"value": float(value[0]) if isinstance(value, tuple) else float(value),
                  "hits": sum(stats.cache_hits.values()), "misses": sum(stats.cache_misses.values())}))
"""


def copy_sources(folder: Path, modules: tuple[str, ...]) -> None:
    """Copy ``modules`` (paths under src/) into the package ``folder/copied``, their project imports
    moved into it as a build's FMUs ship them (:func:`build.vendored`)."""
    for module in modules:
        target = folder / "copied" / module
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(build.vendored(SRC / module, "copied"))


def probe(folder: Path, cache: Path, module: str, function: str, **env) -> dict:
    env = {**os.environ, "EMFF_CACHE_DIR": str(cache), **env}
    result = subprocess.run([sys.executable, "-c", PROBE, str(folder), module, function], capture_output=True,
                            text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr
    return {**json.loads(result.stdout.strip().splitlines()[-1]), "stderr": result.stderr}


def test_a_copy_in_another_folder_reuses_the_compiled_loops(tmp_path):
    for name in ("first", "second"):   # two extractions of the same FMU: same package name, new path
        copy_sources(tmp_path / name, EM_MODULES)
    cache = tmp_path / "cache"
    first = probe(tmp_path / "first", cache, "copied.orbit_plant.electromagnetics", "closest_pair")
    folders = sorted(os.listdir(cache))
    second = probe(tmp_path / "second", cache, "copied.orbit_plant.electromagnetics", "closest_pair")
    assert first["misses"] == 1 and first["hits"] == 0      # compiled, then stored
    assert second["hits"] == 1 and second["misses"] == 0    # loaded, not compiled
    assert len(folders) == 1 and folders[0].startswith("copied.orbit_plant.electromagnetics-")
    assert sorted(os.listdir(cache)) == folders


BASE = """from .compiled import jit

SCALE = {scale}


@jit
def scaled(r):
    return SCALE * r[1, 0]
"""

USER = """from .base import scaled
from .compiled import jit


@jit
def twice_scaled(r):
    return 2.0 * scaled(r)
"""


def test_editing_an_imported_compiled_module_invalidates_the_importer(tmp_path):
    """Numba compiles ``scaled`` (and SCALE) into ``twice_scaled``: user.py's cache folder must change
    when base.py does, although user.py itself does not."""
    for name, scale in (("first", 1.0), ("second", 5.0)):
        package = tmp_path / name / "copied"
        package.mkdir(parents=True)
        shutil.copy(COMPILED, package / "compiled.py")
        (package / "base.py").write_text(BASE.format(scale=scale))
        (package / "user.py").write_text(USER)
    cache = tmp_path / "cache"
    first = probe(tmp_path / "first", cache, "copied.user", "twice_scaled")
    again = probe(tmp_path / "first", cache, "copied.user", "twice_scaled")
    second = probe(tmp_path / "second", cache, "copied.user", "twice_scaled")
    assert (first["value"], first["misses"]) == (6.0, 1)
    assert (again["value"], again["hits"], again["misses"]) == (6.0, 1, 0)
    assert (second["value"], second["hits"], second["misses"]) == (30.0, 0, 1)
    users = [folder for folder in os.listdir(cache) if folder.startswith("copied.user-")]
    assert len(users) == 2


TWO_LOOPS = """from .compiled import jit


@jit
def first(r):
    return r[1, 0]


@jit
def second(r):
    return first(r) + r[1, 1]
"""


def test_a_process_that_compiles_says_so_once(tmp_path):
    package = tmp_path / "src" / "copied"
    package.mkdir(parents=True)
    shutil.copy(COMPILED, package / "compiled.py")
    (package / "loops.py").write_text(TWO_LOOPS)
    cold = probe(tmp_path / "src", tmp_path / "cache", "copied.loops", "second")
    warm = probe(tmp_path / "src", tmp_path / "cache", "copied.loops", "second")
    assert cold["misses"] == 1 and cold["value"] == 7.0
    lines = cold["stderr"].splitlines()
    assert len(lines) == 1 and lines[0].startswith("emff: compiling the numba kernels (copied.loops first)"), lines
    assert str(tmp_path / "cache") in lines[0]
    assert warm["hits"] == 1 and warm["stderr"] == ""


def test_an_unwritable_cache_falls_back_to_a_temporary_folder(tmp_path):
    """As root, permissions do not stop writes: the cache is asked for below a regular file."""
    copy_sources(tmp_path / "first", EM_MODULES)
    (tmp_path / "file").write_text("")
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    results = [probe(tmp_path / "first", tmp_path / "file" / "sub", "copied.orbit_plant.electromagnetics",
                     "closest_pair", TMPDIR=str(temporary)) for _ in range(2)]
    fallback = temporary / f"emff-fmi-{os.getuid()}"
    for result, compiles in zip(results, (1, 0)):
        lines = result["stderr"].splitlines()
        assert lines[0] == (f"emff: cannot write the kernel cache {tmp_path / 'file' / 'sub'} (Not a directory); "
                            f"using {fallback} (set EMFF_CACHE_DIR to a writable folder to keep it)")
        assert len(lines) == 1 + compiles and result["misses"] == compiles   # then loaded from the fallback
    assert [p.name.split("-")[0] for p in fallback.iterdir()] == ["copied.orbit_plant.electromagnetics"]
    assert oct(fallback.stat().st_mode & 0o777) == "0o700"
