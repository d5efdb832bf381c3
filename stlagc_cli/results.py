"""Reading a results directory of ``stlagc simulate`` from Python.

    from stlagc_cli import results

    run = results.open("out")              # check.json, verdict.json, the store, the table
    run.verdict["summary"]["min_robustness"]
    run.agents["robustness"]               # (A,) every agent, from agents.parquet
    run.agents["rho_max"]                  # ... and its check values (funnels, task rule, cluster)
    run.array("rho_psi")[:, :10]           # (K, 10) numpy, read lazily from trajectory.zarr
    ds = run.to_xarray()                   # an xarray.Dataset (needs xarray), lazy

The arrays keep the store's layout: ``x`` has the saved columns only, labelled by ``state``
(each one's column in the full layout); ``rho_psi`` etc. the saved agents, labelled by
``agent`` (their ids). :meth:`Results.trajectory` gives the dict the report reads, whose
``x``/``u`` are indexed by full-layout columns.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from .diagnostics import Span, StlagcError, error
from .outputs.store import STORE, TABLE, read_store, read_table

CHECK, VERDICT = "check.json", "verdict.json"

__all__ = ["Results", "open", "load_directory", "bad_results_file", "LayoutColumns"]


@dataclasses.dataclass(frozen=True, eq=False)
class Results:
    """One results directory.

    Attributes
    ----------
    directory : where it is.
    check : the ``check.json`` document.
    verdict : the ``verdict.json`` document, or None (not simulated, or interrupted).
    arrays : name -> lazy ``zarr.Array`` of ``trajectory.zarr`` (empty when absent).
    attrs : the store's attributes (``saved_arrays``, ``saved_agents``, ``n_agents``, ...).
    """

    directory: Path
    check: dict
    verdict: dict | None
    arrays: dict
    attrs: dict

    @property
    def complete(self) -> bool:
        """``verdict.json`` exists: the run finished writing (it is written last)."""
        return self.verdict is not None

    @property
    def agents(self) -> dict[str, np.ndarray]:
        """The columns of ``agents.parquet`` (one row per agent of the run), or ``{}``.

        The check's columns first, then the verdict's: their names, types and meaning are
        :data:`stlagc_cli.outputs.columns.CHECK_COLUMNS` and
        :data:`~stlagc_cli.outputs.columns.RUN_COLUMNS` (README, "Columns");
        ``input_at_start`` is an object array of arrays. When ``check.json``
        does not list its agents (``check["agents"] is None``, more than 10,000), this
        table is where every agent's values are.
        """
        path = self.directory / TABLE
        return read_table(path) if path.is_file() else {}

    def array(self, name: str) -> np.ndarray:
        """The whole array ``name`` of the store as numpy."""
        return np.asarray(self.arrays[name][...])

    def trajectory(self) -> dict[str, object] | None:
        """The arrays the report reads (``t``, ``x``, ``u``, ``rho_psi``, ..., ``agent_ids``,
        ``x_slices``, ``u_slices``), lazily; ``x``/``u`` indexed by full-layout column."""
        if not self.arrays:
            return None
        a = self.arrays
        out: dict[str, object] = {k: v for k, v in a.items() if k not in ("agent", "state", "input", "time")}
        out["t"] = np.asarray(a["time"][...])
        out["agent_ids"] = np.asarray(a["agent"][...])
        out["x_slices"], out["u_slices"] = np.asarray(a["x_slices"][...]), np.asarray(a["u_slices"][...])
        for name, coord in (("x", "state"), ("u", "input")):
            if name in a:
                out[name] = LayoutColumns(a[name], np.asarray(a[coord][...]))
        return out

    def to_xarray(self):
        """The store as a lazy ``xarray.Dataset`` (dimensions time, state, input, agent)."""
        import xarray as xr

        return xr.open_zarr(self.directory / STORE, zarr_format=3, consolidated=False)


class LayoutColumns:
    """A (K, saved columns) array indexed by full-layout column: ``v[:, [3, 4]]``, ``v[:, 3:5]``.

    A column that was not saved is a ``KeyError``.
    """

    def __init__(self, data, columns: np.ndarray):
        self.data, self.columns = data, np.asarray(columns, np.int64)
        self.shape = (data.shape[0], int(self.columns[-1]) + 1 if len(self.columns) else 0)

    def _positions(self, cols) -> np.ndarray:
        if isinstance(cols, slice):
            cols = np.arange(*cols.indices(self.shape[1]))
        want = np.atleast_1d(np.asarray(cols, np.int64))
        pos = np.searchsorted(self.columns, want)
        ok = (pos < len(self.columns)) & (self.columns[np.minimum(pos, len(self.columns) - 1)] == want) \
            if len(self.columns) else np.zeros(len(want), bool)
        if not ok.all():
            raise KeyError(f"state column {int(want[~ok][0])} was not saved (see --save)")
        return pos

    def __getitem__(self, key) -> np.ndarray:
        rows, cols = key if isinstance(key, tuple) else (key, slice(None))
        pos = self._positions(cols)
        block = np.asarray(self.data[rows, int(pos.min()):int(pos.max()) + 1]) if len(pos) else \
            np.zeros((len(np.arange(self.data.shape[0])[rows]), 0))
        picked = block[..., pos - (pos.min() if len(pos) else 0)]
        return picked[..., 0] if np.ndim(cols) == 0 and not isinstance(cols, slice) else picked

    def __array__(self, dtype=None, copy=None):
        return np.asarray(self.data[...], dtype=dtype)


def open(directory: str | Path) -> Results:  # noqa: A001 - the documented name
    """Open the results directory ``directory`` (located errors as ``stlagc report DIR``)."""
    return load_directory(directory)


def load_directory(directory: str | Path):
    """The :class:`Results` of a results directory: ``check.json`` (required: else
    ``not-a-results-dir``), ``verdict.json`` (None: an unfinished run) and the store; a file
    that cannot be read is a located ``bad-results-file`` (exit 1)."""
    d = Path(directory)
    if not (d / CHECK).is_file():
        raise StlagcError(error("not-a-results-dir", f"{d}/ is not a results directory: it has no {CHECK}",
                                Span(str(d), 0, 0, 0, 0),
                                hint="write one with `stlagc simulate SPEC.yaml --out DIR`, or report a "
                                     "scenario directly with `stlagc report SPEC.yaml`"))
    check = _read_results_json(d / CHECK)
    verdict = _read_results_json(d / VERDICT) if (d / VERDICT).is_file() else None
    arrays: dict[str, object] = {}  # name -> lazy zarr.Array (outputs.store.read_store)
    attrs: dict = {}
    if (d / STORE).exists():
        try:
            arrays, attrs = read_store(d / STORE)
            missing = {"time", "agent", "x_slices", "u_slices"} - set(arrays)
            if missing:
                raise ValueError(f"it has no array {sorted(missing)[0]!r}")
        except Exception as exc:  # zarr raises its own errors for a damaged store  # noqa: BLE001
            raise bad_results_file(d / STORE, exc) from None
    return Results(d, check, verdict, arrays, attrs)


def bad_results_file(path: Path, exc: Exception) -> StlagcError:
    """The located ``bad-results-file`` error of a file of a results directory that cannot be read."""
    return StlagcError(error("bad-results-file", f"cannot read {path.name}: {exc}", Span(str(path), 0, 0, 0, 0),
                             hint="rewrite the directory with `stlagc simulate SPEC.yaml --out DIR`"))


def _read_results_json(path: Path) -> dict:
    try:
        data = _read_json(path)
    except json.JSONDecodeError as exc:
        raise StlagcError(error("bad-results-file", f"{path.name} is not valid JSON: {exc.msg}",
                                Span.point(str(path), exc.lineno, exc.colno),
                                hint="rewrite the directory with `stlagc simulate SPEC.yaml --out DIR`")) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StlagcError(error("bad-results-file", f"cannot read {path.name}: {exc}", Span(str(path), 0, 0, 0, 0),
                                hint="rewrite the directory with `stlagc simulate SPEC.yaml --out DIR`")) from None
    if not isinstance(data, dict):
        raise StlagcError(error("bad-results-file", f"{path.name} holds a JSON {type(data).__name__}, not an object",
                                Span(str(path), 0, 0, 0, 0),
                                hint="rewrite the directory with `stlagc simulate SPEC.yaml --out DIR`"))
    return data


def _read_json(path: Path) -> dict:
    with path.open(encoding="utf-8") as fh:
        return json.load(fh)  # accepts Infinity/NaN as Python's json.dumps writes them

