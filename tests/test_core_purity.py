"""The physics core and the laws are plain numpy: importing them loads no FMI package."""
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
