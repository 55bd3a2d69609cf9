"""The ecos CLI (PyPI ``ecospy``) in tests: its system library, its binaries, a run and its CSV.

ecos exits 0 and writes zeros when an FMU fails to instantiate or step, so callers check that an
output they expect to move is not zero (:func:`moving`)."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path


def tbb_problem() -> str | None:
    """None if Debian's libtbb12 (the ecos CLI needs it) is there or could be installed, else why not."""
    def present():
        return "libtbb.so.12" in subprocess.run(["ldconfig", "-p"], capture_output=True, text=True).stdout
    if present():
        return None
    if os.geteuid() != 0 or not shutil.which("apt-get"):
        return "the ecos CLI needs Debian's libtbb12: not installed, and not root with apt-get to install it"
    for command in (["apt-get", "install", "-y", "-q", "libtbb12"], ["apt-get", "update", "-q"],
                    ["apt-get", "install", "-y", "-q", "libtbb12"]):
        subprocess.run(command, capture_output=True, timeout=600)
        if present():
            return None
    return "the ecos CLI needs Debian's libtbb12: apt-get install libtbb12 failed"


def ecos_of(python: Path) -> Path:
    """The ecos CLI of the venv of ``python`` (pip ecospy), made executable (it ships without the bit)."""
    binaries = next(python.parent.parent.glob("lib/python*/site-packages/ecospy/binaries"))
    for name in ("ecos", "proxyfmu"):
        (binaries / name).chmod(0o755)
    return binaries / "ecos"


def install_ecos(folder: Path) -> Path | str:
    """A throwaway venv at ``folder`` with ecospy: its ecos CLI, or why there is none."""
    problem = tbb_problem()
    if problem:
        return problem
    subprocess.run([sys.executable, "-m", "venv", str(folder)], check=True, capture_output=True, timeout=300)
    python = folder / "bin" / "python"
    done = subprocess.run([str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check", "ecospy"],
                          capture_output=True, text=True, timeout=600)
    if done.returncode != 0:
        return f"pip install ecospy failed: {done.stderr.strip()[-500:]}"
    return ecos_of(python)


def simulate(ecos: Path, path: Path, folder: Path, stop_time: float, step_size: float, *options: str,
             env: dict | None = None) -> dict[str, tuple[str, ...]]:
    """Run ``ecos simulate`` on an FMU or SSP in ``folder`` (single-threaded); the CSV's columns as
    written, by header (``component::variable[TYPE]``)."""
    folder.mkdir(parents=True)
    command = [str(ecos), "simulate", "--path", str(path), "--stopTime", str(stop_time), "--stepSize",
               str(step_size), "--noParallel", *options]
    done = subprocess.run(command, cwd=folder, env=env, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, f"{command}: {done.stdout[-2000:]}\n{done.stderr[-2000:]}"
    header, *rows = next(folder.glob("*.csv")).read_text().splitlines()
    return dict(zip(header.split(", "), zip(*(row.split(", ") for row in rows))))


def moving(columns: dict[str, tuple[str, ...]], variable: str, what: str) -> tuple[str, ...]:
    """The column of ``variable`` (``component::name`` or just ``name``), which must not end at 0."""
    column = next(values for header, values in columns.items()
                  if header.endswith(f"::{variable}[REAL]") or header == f"{variable}[REAL]")
    assert float(column[-1]) != 0.0, f"ecos: {what} {variable} reads 0"
    return column
