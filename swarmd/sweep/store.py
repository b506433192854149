"""A sweep's rows on disk: DIR/runs.csv, one line appended and flushed as each run finishes (a
killed sweep loses only the runs in flight), and DIR/runs.parquet, the same rows in run order
with typed columns, written from the CSV at the end (and so again on resume). A DIR is one
study's: its rows are refused to another study, and to the same study unless resumed."""

from __future__ import annotations

import csv
import io
import json
import os
from pathlib import Path
from types import TracebackType
from typing import Any, TextIO

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq

from swarmd.errors import ConfigError

CSV = "runs.csv"
PARQUET = "runs.parquet"
TEXT_COLUMNS = ("study", "run_id", "worker", "error")
INT_COLUMNS = ("run", "seed")


def _cell(value: object) -> str:
    """A CSV cell: null as empty, floats as repr (they read back bit for bit)."""
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, list | dict):
        return json.dumps(value)
    return str(value)


def _complete_lines(path: Path) -> str:
    """The CSV's text up to its last complete line (a kill may cut the last one short), and the
    file truncated to it."""
    text = path.read_text(encoding="utf-8")
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
        with path.open("r+", encoding="utf-8") as f:
            f.truncate(len(text.encode("utf-8")))
    return text


class RunStore:
    """The rows of one study in `folder`; a context manager holding runs.csv open to append."""

    def __init__(self, folder: Path, study: str, columns: list[str], *, resume: bool) -> None:
        self.folder = folder
        self.study = study
        self.columns = columns
        self.done: set[str] = set()
        self._file: TextIO | None = None
        try:
            folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ConfigError(
                f"--out: cannot create directory {str(folder)!r}: {exc.strerror}"
            ) from None
        path = folder / CSV
        if path.exists():
            self.done = self._existing(path, resume)

    @property
    def csv_path(self) -> Path:
        return self.folder / CSV

    @property
    def parquet_path(self) -> Path:
        return self.folder / PARQUET

    def _existing(self, path: Path, resume: bool) -> set[str]:
        """The run ids already in runs.csv, after checking they are this study's."""
        reader = csv.DictReader(io.StringIO(_complete_lines(path)))
        if reader.fieldnames is None:
            return set()
        where = f"--out: {str(self.folder)!r}"
        studies = set()
        ids = set()
        for row in reader:
            studies.add(row.get("study"))
            ids.add(row.get("run_id") or "")
        others = sorted(str(s) for s in studies - {self.study})
        if others:
            raise ConfigError(f"{where} holds the rows of another study ({', '.join(others)})")
        if list(reader.fieldnames) != self.columns:
            raise ConfigError(f"{where} holds rows of study {self.study!r} with other columns")
        if not resume and ids:
            raise ConfigError(
                f"{where} already holds {len(ids)} runs of {self.study!r}: "
                "pass --resume to go on with them, or choose another DIR"
            )
        return ids

    def __enter__(self) -> RunStore:
        fresh = not self.csv_path.exists() or self.csv_path.stat().st_size == 0
        self._file = self.csv_path.open("a", encoding="utf-8", newline="")
        if fresh:
            self._write([*self.columns])
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def _write(self, cells: list[str]) -> None:
        assert self._file is not None, "use RunStore as a context manager"
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(cells)
        self._file.write(buf.getvalue())  # one write per line: a kill cuts at most this line
        self._file.flush()
        os.fsync(self._file.fileno())

    def append(self, row: dict[str, Any]) -> None:
        """Append one finished run's row, flushed to disk."""
        self._write([_cell(row.get(c)) for c in self.columns])
        self.done.add(str(row["run_id"]))

    def write_parquet(self) -> Path:
        """runs.parquet from runs.csv, sorted by run order."""
        table = read_csv_table(self.csv_path)
        pq.write_table(table.sort_by("run"), self.parquet_path)
        return self.parquet_path


def read_csv_table(path: Path) -> pa.Table:
    """runs.csv as an Arrow table: text and integer columns as such, the others inferred
    (numbers, true/false), empty cells null; a column null throughout is float64."""
    with path.open(encoding="utf-8", newline="") as f:
        header = next(csv.reader(f))
    types = {c: pa.string() for c in TEXT_COLUMNS if c in header}
    types |= {c: pa.int64() for c in INT_COLUMNS if c in header}
    convert = pacsv.ConvertOptions(
        column_types=types,
        strings_can_be_null=True,
        null_values=[""],
        true_values=["True"],
        false_values=["False"],
    )
    table = pacsv.read_csv(path, convert_options=convert)
    for i, column in enumerate(table.schema):  # a metric null in every run is still a number
        if pa.types.is_null(column.type):
            table = table.set_column(i, column.name, table.column(i).cast(pa.float64()))
    return table
