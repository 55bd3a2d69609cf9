"""Drive one FMU instance from a script of FMI calls in the C host tests/c_host/fmi_script.c, in
a subprocess of its own (no Python in the host: the FMU starts its own), and read back what each
call returned and logged."""
from __future__ import annotations

import shutil
import subprocess
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
from fmpy import read_model_description

SOURCE = Path(__file__).with_name("fmi_script.c")
FAILING_ALLOC = Path(__file__).with_name("failing_alloc.c")
STATUS = {0: "OK", 1: "Warning", 2: "Discard", 3: "Error", 4: "Fatal", 5: "Pending"}


def compile_script_host(folder: Path) -> Path:
    """tests/c_host/fmi_script.c compiled into ``folder``."""
    compiler = shutil.which("cc") or shutil.which("gcc")
    if compiler is None:
        raise RuntimeError("the C-host tests need a C compiler (cc)")
    binary = folder / "fmi_script"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([compiler, "-O1", f"-I{headers}", str(SOURCE), "-o", str(binary), "-ldl"], check=True)
    return binary


def compile_failing_allocator(folder: Path) -> Path:
    """tests/c_host/failing_alloc.c compiled into ``folder``: an LD_PRELOAD library (see there)."""
    library = folder / "failing_alloc.so"
    subprocess.run([shutil.which("cc") or "gcc", "-shared", "-fPIC", "-O1", str(FAILING_ALLOC), "-o", str(library),
                    "-ldl"], check=True)
    return library


@dataclass(frozen=True)
class Variable:
    vr: int
    type: str
    causality: str
    variability: str


class Fmu:
    """An FMU extracted into ``folder``, with its variables by name."""

    def __init__(self, fmu: Path, folder: Path):
        self.name = fmu.stem
        folder.mkdir(parents=True, exist_ok=True)
        with zipfile.ZipFile(fmu) as archive:
            archive.extractall(folder)
        md = read_model_description(str(fmu))
        self.guid = md.guid
        self.step = (float(md.defaultExperiment.stepSize) if md.defaultExperiment and md.defaultExperiment.stepSize
                     else None)
        self.binary = folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"
        self.resources = (folder / "resources").as_uri()
        self.variables = {v.name: Variable(v.valueReference, v.type, v.causality, v.variability or "continuous")
                          for v in md.modelVariables}

    def vr(self, name: str) -> int:
        return self.variables[name].vr

    def first(self, **where) -> str:
        """The name of the first variable with these attributes (type=..., causality=...)."""
        return next(n for n, v in self.variables.items() if all(getattr(v, k) == w for k, w in where.items()))


@dataclass
class Call:
    line: str                  # the script line
    status: str | None         # "OK", "Error", ... or None if the process ended before it returned
    messages: list[tuple[str, str]] = field(default_factory=list)   # (status, text) logged during it
    values: list[tuple[int, str]] = field(default_factory=list)     # (vr, value) read

    def errors(self) -> str:
        return "\n".join(text for status, text in self.messages if status in ("Error", "Fatal"))


@dataclass
class Run:
    returncode: int
    calls: list[Call]
    stderr: str
    output: list[str]          # stdout lines not belonging to a call (rss ...)

    @property
    def clean(self) -> bool:
        return self.returncode == 0 and "corrupted" not in self.stderr and "double free" not in self.stderr


def run(host: Path, fmu: Fmu, lines: list[str], timeout: float = 120.0, env: dict | None = None) -> Run:
    """Run the script ``lines`` (see fmi_script.c) on ``fmu`` in the C host, with only ``PATH`` and
    ``env`` in its environment; every call is bounded by 10 s in the host (SIGALRM), the whole run
    by ``timeout``."""
    try:
        done = subprocess.run([str(host), str(fmu.binary), fmu.resources, fmu.guid], input="\n".join(lines) + "\n",
                              capture_output=True, text=True, timeout=timeout,
                              env={"PATH": "/usr/bin:/bin", **(env or {})})
        returncode, stdout, stderr = done.returncode, done.stdout, done.stderr
    except subprocess.TimeoutExpired as exc:
        returncode, stdout = -999, (exc.stdout or b"").decode() if isinstance(exc.stdout, bytes) else exc.stdout or ""
        stderr = f"timed out after {timeout} s"
    calls, pending, extra = [], Call("", None), []
    commands = iter(line for line in lines if line.split() and line.split()[0] not in ("rss", "quit"))
    for out in stdout.splitlines():
        kind, _, rest = out.partition(" ")
        if kind == "log":
            status, _, text = rest.partition(" ")
            pending.messages.append((STATUS.get(int(status), status), text))
        elif kind == "=":
            pending.line = next(commands, "?")
            status = rest.rpartition(" ")[2]
            pending.status = STATUS.get(int(status), status) if status.lstrip("-").isdigit() else status
            calls.append(pending)
            pending = Call("", None)
        elif kind == "v" and calls:
            vr, _, value = rest.partition(" ")
            calls[-1].values.append((int(vr), value))
        else:
            extra.append(out)
    if returncode != 0 or pending.messages:
        pending.line = next(commands, "(end of script)")
        calls.append(pending)   # the call the process ended in
    return Run(returncode, calls, stderr, extra)
