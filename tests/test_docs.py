"""Documentation: the FMU pages' variable tables match the built FMUs, and the repository stands alone.

Validated: regenerating every table in ``docs/`` from a fresh build of all FMUs (``fmu_dir``) changes
nothing, i.e. the tables are those of ``python -m emff_system.docs`` (the controller contract's
page too, and a stale contract table is found); array elements collapse into one
row with a generalised description; no tracked file points outside the repository.
"""
from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from emff_system import docs, variable_rows

ROOT = Path(__file__).resolve().parents[1]
# Spelled in pieces so that this file does not match itself.
OUTSIDE = ("shared" + "/spec", "../" + "shared", "developers" + "' guide", "DEVELOPERS" + ".md")


def test_docs_tables_are_up_to_date(fmu_dir, tmp_path):
    copy = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", copy)
    changed = docs.write(fmu_dir, copy)
    stale = [path.name for path in changed]
    assert not stale, (f"variable tables out of date in docs/{', docs/'.join(stale)}: "
                       "run python build.py && python -m emff_system.docs")


def test_a_stale_contract_table_is_found(fmu_dir, tmp_path):
    copy = tmp_path / "docs"
    shutil.copytree(ROOT / "docs", copy)
    page = copy / docs.CONTRACT_PAGE
    page.write_text(page.read_text(encoding="utf-8").replace("| `B_earth[k]` | 3 | Real | `T` |",
                                                             "| `B_earth[k]` | 3 | Real | `mT` |"), encoding="utf-8")
    assert docs.write(fmu_dir, copy) == [page]


def test_every_fmu_page_has_a_table(fmu_dir):
    pages = docs.tables(fmu_dir, ROOT / "docs")
    assert ROOT / "docs" / docs.SYSTEM_PAGE in pages
    assert ROOT / "docs" / docs.CONTRACT_PAGE in pages
    for path in pages:
        text = path.read_text(encoding="utf-8")
        assert text.count(docs.BEGIN) == 1 and text.count(docs.END) == 1, path.name


def test_array_rows_are_generalised():
    descriptions = {(j, k): f"position of satellite {j}, {'xyz'[k - 1]}, frame I" for j in (1, 2) for k in (1, 2, 3)}
    assert variable_rows.generalise(descriptions) == ("position of satellite j, component k, frame I", ("j", "k"))
    inertia = {(j, k, l): f"inertia of satellite {j}, element ({k},{l}), body frame B_{j}"
               for j in (1, 2) for k in (1, 2) for l in (1, 2)}
    assert variable_rows.generalise(inertia)[0] == "inertia of satellite j, element (k,l), body frame B_j"
    assert variable_rows.generalise({(1,): "mass of satellite 1", (2,): "mass of satellite 2"}) == ("mass of satellite j", ("j",))
    assert variable_rows.generalise({(k,): "system angular momentum, , frame I" for k in (1, 2, 3)})[0] == \
        "system angular momentum, frame I"


def test_no_tracked_file_points_outside_the_repository():
    try:
        files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    offenders = []
    for name in filter(None, files.decode().split("\0")):
        path = ROOT / name
        if not path.is_file():
            continue
        text = path.read_bytes().decode("utf-8", errors="ignore").lower()
        offenders += [f"{name}: {word}" for word in OUTSIDE if word.lower() in text]
    assert not offenders, "references outside the repository:\n" + "\n".join(offenders)
