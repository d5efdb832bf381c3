"""Reading a results directory and writing the report atomically.

The trajectory is ``trajectory.zarr`` (read lazily); a directory written before the store
(``trajectory.npz``) is still read. Above ``CHECK_AGENTS_LISTED`` agents ``check.json`` does
not list the agents (``agents`` is null): their columns are read from ``agents.parquet``
(:func:`read_agent_table`) and travel with the check document (:class:`CheckDocument`).
"""

from __future__ import annotations

import zipfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..atomic import write_text_atomic
from ..diagnostics import UsageError, error
from ..results import bad_results_file, load_directory  # the results reader owns a directory's files

CHECK, VERDICT, TRAJECTORY, STORE = "check.json", "verdict.json", "trajectory.npz", "trajectory.zarr"
TABLE = "agents.parquet"


class CheckDocument(dict):
    """``check.json`` as a dict, with ``agent_table``: the columns of ``agents.parquet`` when
    the document does not list its agents (else None). JSON-serialisable as the dict it is."""

    agent_table: dict | None = None


def read_agent_table(path: str | Path) -> dict[str, object]:
    """The columns of ``agents.parquet`` the report reads: numpy arrays, and the string
    columns as :class:`~stlagc_cli.report.agents.Strings` (dictionary-encoded, no
    Python string per row). Raises ``KeyError`` for a missing column, pyarrow's errors for
    a file that is not Parquet."""
    import pyarrow.parquet as pq

    from ..outputs.columns import CHECK_COLUMNS, RUN_COLUMNS, column
    from .agents import TABLE_OPTIONAL, TABLE_REQUIRED, VERDICT_COLUMNS, VERDICT_OPTIONAL, Strings

    schema = pq.read_schema(path)
    missing = [k for k in TABLE_REQUIRED if k not in schema.names]
    if missing:
        raise KeyError(missing[0])
    read = set(TABLE_REQUIRED + TABLE_OPTIONAL + VERDICT_COLUMNS + VERDICT_OPTIONAL)
    wanted = [k for k in schema.names if k in read]
    # the text columns read dictionary-encoded: 10^6 rows, a few distinct texts
    texts = [k for k in wanted if column(CHECK_COLUMNS + RUN_COLUMNS, k).dtype == "string"]
    table = pq.read_table(path, columns=wanted, read_dictionary=texts)
    out: dict[str, object] = {}
    for name in wanted:
        col = table.column(name)
        out[name] = Strings.from_arrow(col) if name in texts else col.to_numpy()
    return out


def _npz_member_memmap(path: Path, info: zipfile.ZipInfo) -> np.ndarray | None:
    """A read-only memmap of an uncompressed ``.npy`` member of an ``.npz``, else None."""
    if info.compress_type != zipfile.ZIP_STORED or info.flag_bits & 0x1:
        return None
    with path.open("rb") as fh:
        fh.seek(info.header_offset)
        local = fh.read(30)
        if local[:4] != b"PK\x03\x04":
            return None
        name_len = int.from_bytes(local[26:28], "little")
        extra_len = int.from_bytes(local[28:30], "little")
        start = info.header_offset + 30 + name_len + extra_len
        fh.seek(start)
        try:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, fortran, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                return None
        except ValueError:
            return None
        if dtype.hasobject:
            return None
        offset = fh.tell()
    if int(np.prod(shape)) == 0:
        return np.zeros(shape, dtype=dtype)
    return np.memmap(path, dtype=dtype, mode="r", offset=offset, shape=shape,
                     order="F" if fortran else "C")


def load_trajectory(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of ``trajectory.npz``. Uncompressed members are memory-mapped, so a
    report of 100,000 agents reads only the columns it plots."""
    path = Path(path)
    out: dict[str, np.ndarray] = {}
    with zipfile.ZipFile(path) as zf:
        infos = {i.filename: i for i in zf.infolist()}
    lazy = None
    for fname, info in infos.items():
        if not fname.endswith(".npy"):
            continue
        key = fname[:-4]
        arr = _npz_member_memmap(path, info)
        if arr is None:
            if lazy is None:
                lazy = np.load(path, allow_pickle=False)
            arr = lazy[key]
        out[key] = arr
    return out


def load_results(directory: str | Path, sets: Sequence[str] | None = None
                 ) -> tuple[dict, dict | None, dict[str, np.ndarray] | None]:
    """``(check, verdict, trajectory)`` from a results directory; the last two may be None.

    A directory ``stlagc simulate`` did not write (no ``check.json``) or whose JSON cannot
    be read is a located :class:`StlagcError` (exit 1); ``sets`` (the command's ``--set``
    items) must be empty, since a results directory is a finished run: a :class:`UsageError`.
    """
    d = Path(directory)
    if sets:
        raise UsageError(error("set-with-results", f"--set {sets[0]} cannot change a finished run in {d}/",
                               hint="--set applies to a scenario: run `stlagc report SPEC.yaml --set ...`, "
                                    "or `stlagc simulate SPEC.yaml --set ... --out DIR` and then report DIR"))
    r = load_directory(d)
    check = CheckDocument(r.check)
    if "agents" in check and check["agents"] is None:  # above CHECK_AGENTS_LISTED: agents.parquet has them
        check.agent_table = _agent_table(d / TABLE, int((check.get("summary") or {}).get("agents") or 0))
    traj = r.trajectory()
    if traj is None and (d / TRAJECTORY).is_file():
        try:
            traj = load_trajectory(d / TRAJECTORY)
        except (OSError, ValueError, zipfile.BadZipFile) as exc:
            raise bad_results_file(d / TRAJECTORY, exc) from None
    return check, r.verdict, traj


def _agent_table(path: Path, agents: int) -> dict[str, object]:
    """``agents.parquet`` of a check.json that does not list its agents (``agents`` rows)."""
    if not path.is_file():
        exc: Exception = FileNotFoundError("it is missing, and check.json does not list the agents")
        raise bad_results_file(path, exc)
    try:
        table = read_agent_table(path)
    except KeyError as exc:
        raise bad_results_file(path, ValueError(f"it has no column {exc.args[0]!r}")) from None
    except Exception as exc:  # pyarrow raises its own errors for a damaged file  # noqa: BLE001
        raise bad_results_file(path, exc) from None
    n_rows = len(np.asarray(table["id"]))  # "id" is a numeric column: read_agent_table's numpy array
    if agents and n_rows != agents:
        raise bad_results_file(path, ValueError(f"it has {n_rows:,} rows, check.json {agents:,} agents"))
    return table


def write_report(path: str | Path, html: str) -> None:
    """Write ``html`` to ``path`` (UTF-8) all or nothing; missing directories are created."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, html)
