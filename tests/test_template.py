"""The controller template (examples/controller_template): the commands of its README, run as
written (a short run instead of 600 s), build, complete, validate and swap its FMU, and the swapped
system runs with the formation held and no allocator failure."""
import csv
import re
import shlex
import subprocess
import sys
from pathlib import Path

import numpy as np

from emff_system.scenarios import scenarios

ROOT = Path(__file__).resolve().parents[1]
TEMPLATE = ROOT / "examples" / "controller_template"
STOP_TIME = 20.0   # s, instead of the README's 600
PROGRAMS = {"python": [sys.executable], "pythonfmu": [sys.executable, "-m", "pythonfmu"],
            "fmpy": [sys.executable, "-m", "fmpy"]}


def readme_commands() -> list[list[str]]:
    """The commands of the README's "Commands" block, as argument lists."""
    text = (TEMPLATE / "README.md").read_text()
    block = re.search(r"## Commands.*?```bash\n(.*?)```", text, re.S).group(1)
    return [shlex.split(line) for line in block.splitlines() if line.strip()]


def _recorded(csv_path: Path) -> dict[str, np.ndarray]:
    with open(csv_path, newline="") as file:
        rows = list(csv.reader(file))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def test_readme_commands_build_swap_and_run_the_template(ssp_dir, tmp_path):
    commands = readme_commands()
    assert [c[0] for c in commands] == ["pythonfmu", "python", "fmpy", "python", "python"]
    assert commands[0][:2] == ["pythonfmu", "build"] and "pd_controller.py" in commands[0]
    assert commands[-1][:4] == ["python", "-m", "emff_system", "run"]
    (tmp_path / "pd_controller.py").write_bytes((TEMPLATE / "pd_controller.py").read_bytes())
    (tmp_path / "ssp").symlink_to(ssp_dir)
    env = {"PYTHONPATH": str(ROOT / "src"), "PATH": str(Path(sys.executable).parent) + ":/usr/bin:/bin"}
    results = tmp_path / "results"
    for command in commands:
        args = PROGRAMS[command[0]] + command[1:]
        if command[1:4] == ["-m", "emff_system", "run"]:
            args = [str(STOP_TIME) if a == "600" else a for a in args] + ["--results", str(results), "--quiet"]
        done = subprocess.run(args, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900)
        assert done.returncode == 0, f"{shlex.join(command)}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    assert (tmp_path / "PdController.fmu").is_file() and (tmp_path / "my.ssp").is_file()
    [recording] = sorted(results.rglob("*.csv"))
    values = _recorded(recording)
    assert values["time"][-1] >= STOP_TIME - 0.2
    targets = scenarios()["maintenance"].targets
    r, sigma = (np.array([[values[f"plant.{name}[{j},{k}]"] for k in (1, 2, 3)] for j in range(1, 6)])
                .transpose(2, 0, 1) for name in ("r", "sigma"))   # (samples, n, 3)
    error = np.linalg.norm(r - targets, axis=2)
    assert np.isfinite(error).all() and error.max() < 5e-3            # m: the formation is held
    assert np.isfinite(sigma).all() and np.abs(sigma).max() < 1e-4    # attitudes stay near the targets
    assert values["allocator.failures"][-1] == 0
    assert np.abs(values["allocator.status"]).max() == 0
