"""The FMUs' Python runtime: what they need, and whether a Python interpreter provides it.

Standard library only. Every FMU ships this file as ``resources/emff_runtime.py`` next to
``resources/requirements.txt``. The FMU's C shim (shim_runtime.c) runs it as a script with a candidate
interpreter, ``python -I emff_runtime.py REQUIREMENTS``, and reads its output: ``key=value`` lines
(``libpython``, ``home``, ``prefix``, ``exec_prefix``, ``base_prefix``, ``base_exec_prefix``,
``executable``; one ``path`` line per module-search-path entry) when the interpreter is suitable,
``problem=...`` lines when it is not. ``python -m emff_system doctor`` uses the same functions.

``python -m emff_system doctor FMU`` (:func:`doctor`) gives the same verdicts before a host tries.

requirements.txt is pip's format with the exact versions the FMU was built and tested with (those
reproduce the build's results bitwise) and two comment lines read here, ``# python: X.Y`` and
``# build-python: PATH`` (the build's interpreter). Rule at run time: CPython X.Y with a shared
libpython, and every listed package importable with the same major.minor as its pin.
"""
from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from importlib import metadata

PIN = re.compile(r"^\s*([A-Za-z0-9_.\-]+)\s*==\s*([^\s;#]+)")
HEADER = re.compile(r"^#\s*(python|build-python):\s*(.+?)\s*$")


def read_requirements(path: str) -> tuple[dict, dict]:
    """``({distribution: pinned version}, {"python": "X.Y", "build-python": path})`` of a
    requirements.txt written by build.py."""
    pins, header = {}, {}
    with open(path, encoding="utf-8") as lines:
        for line in lines:
            if m := HEADER.match(line):
                header[m.group(1)] = m.group(2)
            elif m := PIN.match(line):
                pins[m.group(1)] = m.group(2)
    return pins, header


def major_minor(version: str) -> tuple:
    return tuple(version.split(".")[:2])


def libpython() -> str | None:
    """This interpreter's shared libpython, or None (a static build)."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        return None
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    for name in (sysconfig.get_config_var("INSTSONAME"), sysconfig.get_config_var("LDLIBRARY")):
        for folder in (libdir, os.path.join(libdir, sysconfig.get_config_var("MULTIARCH") or ""),
                       sysconfig.get_config_var("LIBPL") or ""):
            if name and os.path.isfile(os.path.join(folder, name)):
                return os.path.join(folder, name)
    return None


def problems(requirements: str) -> list[str]:
    """Why this interpreter cannot run the FMU of ``requirements`` (a requirements.txt path); empty
    if it can."""
    pins, header = read_requirements(requirements)
    found = []
    here = f"{sys.version_info[0]}.{sys.version_info[1]}"
    if sys.implementation.name != "cpython" or here != header.get("python"):
        found.append(f"{sys.implementation.name} {here}, needs CPython {header.get('python')}")
    if libpython() is None:
        found.append("no shared libpython (a Python built without --enable-shared)")
    for name, pinned in pins.items():
        try:
            installed = metadata.version(name)
        except metadata.PackageNotFoundError:
            found.append(f"{name} missing (needs {name}=={pinned})")
            continue
        if major_minor(installed) != major_minor(pinned):
            found.append(f"{name} {installed}, needs {'.'.join(major_minor(pinned))}.x (built with {pinned})")
    return found


def report() -> list[str]:
    """The ``key=value`` lines the shim starts this interpreter from."""
    lines = [f"libpython={libpython()}", f"home={sys.base_prefix}", f"prefix={sys.prefix}",
             f"exec_prefix={sys.exec_prefix}", f"base_prefix={sys.base_prefix}",
             f"base_exec_prefix={sys.base_exec_prefix}", f"executable={sys.executable}"]
    return lines + [f"path={entry}" for entry in sys.path if entry and entry != os.path.dirname(__file__)]


def probe(executable: str, resources: str) -> list[str]:
    """Run this check with another interpreter, as the shim does; its problems (empty: suitable)."""
    script, requirements = (os.path.join(resources, f) for f in ("emff_runtime.py", "requirements.txt"))
    try:
        done = subprocess.run([executable, "-I", script, requirements], capture_output=True, text=True,
                              timeout=120)
    except OSError as exc:
        return [f"cannot run: {exc.strerror}"]
    except subprocess.TimeoutExpired:
        return ["the check did not finish within 120 s"]
    lines = done.stdout.splitlines()
    found = [line.removeprefix("problem=") for line in lines if line.startswith("problem=")]
    if done.returncode and not found:
        found.append(f"the check exited with status {done.returncode}: {done.stderr.strip()[-300:]}")
    return found


def doctor(fmu: str) -> int:
    """Print whether the FMU can run on this machine, candidate by candidate in the shim's order,
    and what to install if not; 0 if some host can run it, else 1."""
    if not zipfile.is_zipfile(fmu):
        print(f"{fmu}: not an FMU (no such file, or not a zip archive)")
        return 1
    with tempfile.TemporaryDirectory(prefix="emff_doctor_") as resources:
        with zipfile.ZipFile(fmu) as archive:
            names = set(archive.namelist())
            for name in ("emff_runtime.py", "requirements.txt"):
                if f"resources/{name}" not in names:
                    print(f"{fmu}: no resources/{name}: built before the relocatable runtime, rebuild it")
                    return 1
                with open(os.path.join(resources, name), "wb") as out:
                    out.write(archive.read(f"resources/{name}"))
        requirements = os.path.join(resources, "requirements.txt")
        pins, header = read_requirements(requirements)
        print(f"{fmu} needs CPython {header.get('python')} with a shared libpython and "
              + ", ".join(f"{n}=={v}" for n, v in pins.items()) + " (same major.minor accepted)")
        here = problems(requirements)
        print(f"  Python hosts (FMPy, ...) use their own interpreter; this one, {sys.executable}: "
              + ("ok" if not here else "; ".join(here)))
        chosen = os.environ.get("EMFF_FMI_PYTHON")
        candidates = ([(f"EMFF_FMI_PYTHON={chosen} (when set, the only one tried)", chosen)] if chosen else
                      [(f"the build environment's Python {header.get('build-python')}", header.get("build-python")),
                       ("python3 on PATH", shutil.which("python3"))])
        print("  Hosts without Python (C/C++ tools) use the first suitable one of:")
        used = None
        for number, (label, executable) in enumerate(candidates, 1):
            found = (probe(executable, resources) if executable and os.path.exists(executable)
                     else ["not found"])
            used = used or (label if not found else None)
            print(f"    {number}. {label}: " + ("ok" + (" (used)" if used == label else "") if not found
                                             else "; ".join(found)))
    if used or not here:
        print("runnable: " + ", ".join(filter(None, [used and "in hosts without Python",
                                                     not here and f"in Python hosts run by {sys.executable}"])))
        return 0
    print(f"not runnable here. Fix: pip install -r requirements.txt (unzip -p {fmu} resources/requirements.txt) "
          f"into a Python {header.get('python')} with a shared libpython, then set EMFF_FMI_PYTHON to its python "
          f"executable, or run the FMU from that Python (FMPy)")
    return 1


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("problem=usage: python -I emff_runtime.py REQUIREMENTS_TXT")
        return 2
    found = problems(argv[1])
    print("\n".join(f"problem={p}" for p in found) if found else "\n".join(report()))
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
