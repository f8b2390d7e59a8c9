"""The result of a run: sampled signals, units, status; CSV, metrics and plots.

Files (written atomically):
- `results.csv`: FMPy's CSV (what `fmpy.util.write_csv` writes and `fmpy.util.read_csv`
  reads): a header of quoted names, `"time"` first, then one row per sample. FMPy's reader
  takes every line after the header as numbers, so units cannot go in the file: they go in
  the sidecar `results.units.json` ({"time": "s", "vehicle.depth": "m", ...}).
- `metrics.json`: `Result.metrics()` plus the message and failing component of a failed run.
- PNG plots, from `cosim.plots`.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from .files import atomic_write, atomic_write_text

IN_MEMORY_BYTES = 256 * 2**20
"""Recorded samples up to this size are loaded into memory when a run ends; a larger record
stays in its (unlinked) spool file, mapped read-only, and is read as it is used."""

CSV_BLOCK_ROWS = 65536
"""Rows formatted at a time when writing a CSV (memory stays bounded for any record)."""


class SampleSpool:
    """The samples of a run, recorded block by block into a file.

    The master writes each sample into `values[row]` (a view of one block: a row per
    sample, a column per recorded name); `flush(rows)` appends the block's first `rows`
    rows, with the sample times (`start + i * interval`, i counted from the first sample)
    in column 0, to the spool file. So memory is one block whatever the run's length.
    `finish` gives the time and the columns: in memory when small (the file removed),
    else mapped from the file, which is unlinked at once (POSIX keeps a mapped file's
    data until the mapping goes) so that nothing is left behind on any way out.
    """

    def __init__(self, n_columns: int, block_rows: int, start: float, interval: float,
                 folder: str | Path | None = None) -> None:
        self.n_columns = n_columns
        self.block = np.full((block_rows, n_columns + 1), np.nan)
        self.values = self.block[:, 1:]
        self.start, self.interval = start, interval
        self.rows = 0
        fd, name = tempfile.mkstemp(prefix="supercav-samples-", suffix=".f8",
                                    dir=None if folder is None else str(folder))
        self.path = Path(name)
        self._file: Any = os.fdopen(fd, "wb")

    def flush(self, rows: int) -> None:
        if rows <= 0 or self._file is None:
            return
        block = self.block[:rows]
        block[:, 0] = self.start + (np.arange(self.rows, self.rows + rows) * self.interval)
        self._file.write(block.tobytes())
        self._file.flush()  # on disk now, not when a buffer fills
        self.rows += rows

    def finish(self, names: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(time, {name: column}) of everything flushed; the spool file is gone after."""
        self._file.close()
        self._file = None
        shape = (self.rows, self.n_columns + 1)
        try:
            if self.rows * shape[1] * 8 <= IN_MEMORY_BYTES:
                data = np.fromfile(self.path, dtype=np.float64).reshape(shape).T.copy()
                columns = list(data)
            else:
                mapped = np.memmap(self.path, dtype=np.float64, mode="r", shape=shape)
                columns = [mapped[:, j] for j in range(shape[1])]
        finally:
            self.discard()
        return columns[0], dict(zip(names, columns[1:], strict=True))

    def discard(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None
        try:
            self.path.unlink()
        except FileNotFoundError:
            pass


def units_path(csv_path: str | Path) -> Path:
    """results.csv -> results.units.json."""
    csv_path = Path(csv_path)
    return csv_path.with_name(csv_path.stem + ".units.json")


@dataclass
class Result:
    """Time responses of one run, in the spirit of python-control's TimeResponseData."""

    time: np.ndarray
    values: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    failed_component: str | None = None
    name: str = ""
    roles: dict[str, Any] = field(default_factory=dict)
    metric_options: dict[str, float] = field(default_factory=dict)
    wall_time: float | None = None
    steps: int | None = None
    stop_signal: int | None = None
    """The signal that interrupted the run (status "interrupted"), else None."""

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    @property
    def names(self) -> list[str]:
        return list(self.values)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "time":
            return self.time
        return self.values[name]

    def __contains__(self, name: object) -> bool:
        return name == "time" or name in self.values

    def __len__(self) -> int:
        return len(self.time)

    def status_line(self) -> str:
        """One line: name, status, and for a failed run the component and message."""
        head = f"{self.name or 'run'}: {self.status}"
        if self.ok:
            return head + f" ({len(self.time)} samples to t={self._t_end()} s)"
        first = self.message.strip().splitlines()[0] if self.message.strip() else ""
        where = f" in {self.failed_component}" if self.failed_component else ""
        return f"{head}{where}: {first}" if first else head + where

    def _t_end(self) -> str:
        return f"{float(self.time[-1]):.10g}" if len(self.time) else "-"

    # ------------------------------------------------------------------ scoring
    def metrics(self) -> dict[str, Any]:
        """Scenario metrics (see cosim.metrics) from the roles; unrecorded ones omitted."""
        from .metrics import compute_metrics

        return compute_metrics(self.time, self.values.get, self.roles, self.metric_options,
                               self.status)

    # ------------------------------------------------------------------ formats
    def to_dict(self) -> dict[str, Any]:
        """Plain lists and strings, ready for json.dumps (NaN becomes None)."""
        def clean(a: np.ndarray) -> list[Any]:
            return [None if not math.isfinite(x) else x for x in a.tolist()]

        return {"name": self.name, "status": self.status, "message": self.message,
                "failed_component": self.failed_component, "time": self.time.tolist(),
                "values": {k: clean(v) for k, v in self.values.items()},
                "units": dict(self.units)}

    def to_structured(self) -> np.ndarray:
        """A structured array with "time" first, as FMPy's simulate_fmu returns."""
        dtype = [("time", np.float64)] + [(n, np.float64) for n in self.values]
        out = np.empty(len(self.time), dtype=dtype)
        out["time"] = self.time
        for n, v in self.values.items():
            out[n] = v
        return out

    def to_pandas(self) -> Any:
        """A pandas DataFrame indexed by time (needs pandas, which supercav does not)."""
        try:
            import pandas as pd
        except ImportError as err:
            raise ImportError("Result.to_pandas needs pandas (pip install pandas)") from err
        frame = pd.DataFrame(self.values, index=pd.Index(self.time, name="time"))
        frame.attrs.update(units=dict(self.units), status=self.status)
        return frame

    def to_csv(self, path: str | Path, units: bool = True) -> Path:
        """FMPy CSV (readable by fmpy.util.read_csv); units in the .units.json sidecar."""
        path = Path(path)
        names = list(self.values)
        for n in names:
            if '"' in n or "," in n:
                raise ValueError(f"cannot write {n!r} to CSV: a name with a comma or quote")
        columns = [self.time] + [self.values[n] for n in names]

        def write(handle: IO[str]) -> None:
            handle.write(",".join(f'"{n}"' for n in ["time", *names]) + "\n")
            for a in range(0, len(self.time), CSV_BLOCK_ROWS):
                data = np.column_stack([c[a:a + CSV_BLOCK_ROWS] for c in columns])
                handle.writelines(",".join(map(repr, row)) + "\n" for row in data.tolist())

        atomic_write(path, write)
        if units:
            table = {"time": "s", **{n: self.units.get(n, "") for n in names}}
            atomic_write_text(units_path(path), json.dumps(table, indent=1) + "\n")
        return path

    def write_metrics(self, path: str | Path) -> Path:
        data = self.metrics()
        if not self.ok:
            data["message"] = self.message
            data["failed_component"] = self.failed_component
        return atomic_write_text(path, json.dumps(data, indent=2) + "\n")

    def plot(self, path_or_dir: str | Path, title: str | None = None) -> list[Path]:
        """PNG panels: a folder gets one PNG per panel group, a .png path one figure."""
        from .plots import plot_result

        return plot_result(self, path_or_dir, title=title)

    def write_outputs(self, out_dir: str | Path, plot: bool = True) -> dict[str, Path]:
        """results.csv (+ results.units.json), metrics.json and, with `plot`, the PNGs."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        written = {"csv": self.to_csv(out / "results.csv"),
                   "units": units_path(out / "results.csv"),
                   "metrics": self.write_metrics(out / "metrics.json")}
        if plot and len(self.time):
            for p in self.plot(out):
                written[p.stem] = p
        return written


def read_results(path: str | Path) -> Result:
    """A Result from a CSV written by `Result.to_csv` or any FMPy-style CSV."""
    from fmpy.util import read_csv

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no results file {path}")
    lines = path.read_text().splitlines()
    if len(lines) == 1:  # a run that failed before its first sample: header only
        names = [n.strip('"') for n in lines[0].split(",") if n.strip('"') != "time"]
        return Result(time=np.zeros(0), values={n: np.zeros(0) for n in names},
                      name=path.stem)
    try:
        data = read_csv(str(path))
    except (ValueError, IndexError) as err:
        raise ValueError(f"{path} is not a results CSV (\"time\",... header and numbers): "
                         f"{err}") from None
    names = [n for n in data.dtype.names if n != "time"]
    if "time" not in data.dtype.names:
        raise ValueError(f"{path} has no \"time\" column")
    units: dict[str, str] = {}
    sidecar = units_path(path)
    if sidecar.is_file():
        try:
            units = {str(k): str(v) for k, v in json.loads(sidecar.read_text()).items()}
        except (ValueError, AttributeError):
            units = {}
    time = np.atleast_1d(np.asarray(data["time"], float))
    values = {n: np.atleast_1d(np.asarray(data[n], float)) for n in names}
    return Result(time=time, values=values, units={n: units.get(n, "") for n in names},
                  name=path.stem)
