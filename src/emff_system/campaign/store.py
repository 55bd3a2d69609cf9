"""A campaign's output folder: the spec it runs, one Parquet file per finished sample, the summary.

    <out>/campaign.json               the spec's key (:meth:`~emff_system.campaign.spec.Spec.key`)
    <out>/<name>.ssp                  a copy of the SSP the samples run
    <out>/rows/sample-000012.parquet  sample 12's row, written when it finished
    <out>/series/sample-000012.parquet  its recorded time series (``--record``)
    <out>/summary.json, *.png         written at the end (:mod:`emff_system.campaign.report`)

``rows/`` is a Parquet dataset (``pyarrow.dataset.dataset(out / "rows")``, ``pandas.read_parquet``).
Each file is written under a temporary name and renamed: a file in ``rows/`` is a whole row, and
the samples with a row are the finished ones that a rerun skips.
"""
from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path

import pyarrow as pa
import pyarrow.dataset as ds
import pyarrow.parquet as pq

from ..results_folder import SUMMARY, write_atomically
from .spec import CampaignError

KEY = "campaign.json"
ROWS, SERIES = "rows", "series"
PLOTS = ("campaign.png", "sweep.png")
FILE = re.compile(r"sample-(\d+)\.parquet")


class Store:
    """The folder ``folder``; see the module docstring."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.rows, self.series = self.folder / ROWS, self.folder / SERIES

    def open(self, key: dict, force: bool = False, ssp: bytes | None = None) -> None:
        """Take the folder for a campaign with ``key``: new, or holding the same campaign (resumed);
        another campaign's folder is refused unless ``force`` (its results are removed first). A
        copy of the SSP (``ssp``, its bytes) is kept in the folder under its name, so that a
        campaign can be resumed after ``build.py`` rewrote the archive."""
        path = self.folder / KEY
        if path.exists():
            try:
                held = json.loads(path.read_text())
            except (OSError, ValueError) as exc:
                raise CampaignError(f"{path}: not a campaign's settings ({exc}): choose another --out, or pass "
                                    f"--force to replace it") from None
            if held != key and not force:
                changed = sorted(k for k in set(held) | set(key) if held.get(k) != key.get(k))
                hint = (f" (the SSP is another file now, e.g. rebuilt: resume with --ssp {self.folder / held['ssp']},"
                        f" the copy kept there)" if changed == ["ssp_sha256"] and (self.folder / held["ssp"]).is_file()
                        else "")
                raise CampaignError(f"{self.folder} holds a campaign with other settings ({', '.join(changed)}){hint}: "
                                    f"rerun it as it was to resume it, choose another --out, or pass --force to "
                                    f"replace its results")
            if held != key:
                for sub in (self.rows, self.series):
                    shutil.rmtree(sub, ignore_errors=True)
                for old in [SUMMARY, *PLOTS, *(held.get("ssp", "") and [held["ssp"]])]:
                    (self.folder / old).unlink(missing_ok=True)
        self.rows.mkdir(parents=True, exist_ok=True)
        write_atomically(path, json.dumps(key, indent=1) + "\n")
        if ssp is not None and not (self.folder / key["ssp"]).is_file():
            write_atomically(self.folder / key["ssp"], ssp)

    def finished(self) -> set[int]:
        """The samples with a row."""
        if not self.rows.is_dir():
            return set()
        return {int(m[1]) for m in map(FILE.fullmatch, os.listdir(self.rows)) if m}

    def write(self, row: dict) -> None:
        """Write one finished sample's row (and its ``series``, popped from it, if any)."""
        series = row.pop("series", None)
        name = f"sample-{row['sample']:06d}.parquet"
        if series is not None:
            self.series.mkdir(exist_ok=True)
            table = pa.table({column: series["data"][:, i] for i, column in enumerate(series["names"])})
            _write_table(self.series / name, table)
        _write_table(self.rows / name, pa.Table.from_pylist([row]))

    def table(self, below: int | None = None) -> pa.Table:
        """Every row (samples below ``below`` when given), sorted by sample."""
        files = sorted(p for p in self.rows.glob("sample-*.parquet")
                       if below is None or int(FILE.fullmatch(p.name)[1]) < below)
        if not files:
            return pa.table({})
        return ds.dataset([str(p) for p in files], format="parquet").to_table().sort_by("sample")


def _write_table(path: Path, table: pa.Table) -> None:
    staged = path.with_name(f".{path.name}.{os.getpid()}")
    pq.write_table(table, staged)
    os.replace(staged, path)
