"""Core tier: the compiled kernels' cache is keyed by module name and content, not by path, so an
FMU's freshly extracted copy of the kernels reuses the code compiled by an earlier process."""
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

KERNELS = Path(__file__).resolve().parents[1] / "src" / "orbit_plant" / "kernels.py"

PROBE = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from copied import kernels
kernels.closest_pair(np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [10.0, 0.0, 0.0]]))
stats = kernels.closest_pair.stats
print(json.dumps({"directory": kernels.cache_directory(), "hits": sum(stats.cache_hits.values()),
                  "misses": sum(stats.cache_misses.values())}))
"""


def probe(folder: Path, cache: Path) -> dict:
    env = {**os.environ, "EMFF_CACHE_DIR": str(cache)}
    result = subprocess.run([sys.executable, "-c", PROBE, str(folder)], capture_output=True, text=True, env=env,
                            timeout=300)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def test_a_copy_in_another_folder_reuses_the_compiled_kernels(tmp_path):
    for name in ("first", "second"):   # two extractions of the same FMU: same package name, new path
        (tmp_path / name / "copied").mkdir(parents=True)
        shutil.copy(KERNELS, tmp_path / name / "copied" / "kernels.py")
    cache = tmp_path / "cache"
    first = probe(tmp_path / "first", cache)
    second = probe(tmp_path / "second", cache)
    assert first["misses"] == 1 and first["hits"] == 0      # compiled, then stored
    assert second["hits"] == 1 and second["misses"] == 0    # loaded, not compiled
    assert Path(first["directory"]).parent == cache
    assert Path(first["directory"]).name.startswith("copied.kernels-")
    assert first["directory"] == second["directory"]
