"""results.csv: one row per run, written whole-line and flushed."""
from __future__ import annotations

import csv
import math
from pathlib import Path

from usv_mj.sweep.spec import AXES, SCALAR_METRICS, VECTOR_METRICS, SweepSpec


# --- the results file -----------------------------------------------------------------------
def columns(spec: SweepSpec) -> list[str]:
    """The header of results.csv: identity, varied values, status, metrics, the rerun command."""
    metric = [f"{n}.{k}" for n in spec.scenario.vessel_names for k in
              (*SCALAR_METRICS, *(f"{m}_{a}" for m in VECTOR_METRICS for a in AXES))]
    fleet = ["min_separation", "collisions"] if len(spec.scenario.vessels) > 1 else []
    return ["run_id", "sample", "seed", "controller", "observer", *spec.varied_columns,
            "status", "diverged_at", "error", "wall_time", *metric, *fleet, "command"]


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ""
    return str(value)


class ResultsWriter:
    """results.csv, one whole line per row, flushed: a killed sweep leaves only complete rows
    (plus at most one torn last line, which :func:`read_results` drops)."""

    def __init__(self, path: Path, fields: list[str], *, append: bool):
        self.fields = fields
        self._file = open(path, "a" if append else "w", newline="", encoding="utf-8")
        self._csv = csv.writer(self._file, lineterminator="\n")
        if not append:
            self._csv.writerow(fields)
            self._file.flush()

    def write(self, row: dict) -> None:
        self._csv.writerow([_cell(row.get(f)) for f in self.fields])
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_results(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """(header, complete rows) of a results.csv; a torn trailing line is cut off the file."""
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "r+b") as f:
            f.truncate(end)
    reader = csv.reader(data[:end].decode("utf-8").splitlines())
    header = next(reader, [])
    rows = [dict(zip(header, r)) for r in reader if len(r) == len(header)]
    return header, rows
