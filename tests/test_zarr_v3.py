"""outputs/zarr_v3.py writes what zarr writes: the same metadata and the same chunk bytes,
read back by zarr (and xarray); and a held (small) run publishes the store a streamed run does."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

zarr = pytest.importorskip("zarr")

from stlagc_cli.outputs.store import compressors  # noqa: E402
from stlagc_cli.outputs.zarr_v3 import ArrayWriter, write_array, write_group  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SPECS = ROOT / "specs"


def _zarr_written(path: Path, value: np.ndarray, chunks, dims, compress=True) -> None:
    arr = zarr.create_array(store=str(path), shape=value.shape, dtype=value.dtype, chunks=chunks,
                            dimension_names=list(dims), fill_value=0, compressors=compressors() if compress else None,
                            zarr_format=3, config={"write_empty_chunks": True})
    if value.size:
        arr[...] = value


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _assert_same_store(ours: Path, theirs: Path) -> None:
    a, b = _files(ours), _files(theirs)
    assert sorted(a) == sorted(b)
    for name in a:
        if name.endswith("zarr.json"):
            assert json.loads(a[name]) == json.loads(b[name]), name
        else:
            assert a[name] == b[name], name


@settings(max_examples=25, deadline=None)
@given(shape=st.tuples(st.integers(0, 23), st.integers(0, 17)), chunks=st.tuples(st.integers(1, 9), st.integers(1, 9)),
       dtype=st.sampled_from(["float64", "int64", "int32", "bool"]), compress=st.booleans(), seed=st.integers(0, 99))
def test_an_array_is_written_as_zarr_writes_it(tmp_path_factory, shape, chunks, dtype, compress, seed):
    value = np.random.default_rng(seed).normal(size=shape) * 100
    value = value > 0 if dtype == "bool" else value.astype(dtype)
    d = tmp_path_factory.mktemp("z")
    write_array(d / "ours", value, chunks, ("time", "agent"), compress=compress)
    _zarr_written(d / "theirs", value, chunks, ("time", "agent"), compress=compress)
    _assert_same_store(d / "ours", d / "theirs")
    back = zarr.open_array(store=str(d / "ours"), mode="r", zarr_format=3)
    np.testing.assert_array_equal(back[...], value)
    assert back.metadata.dimension_names == ("time", "agent")


def test_blocks_of_whole_chunks_and_a_resize_make_the_same_array(tmp_path):
    value = np.arange(7 * 10, dtype=float).reshape(7, 10)
    w = ArrayWriter(tmp_path / "a", (0, 10), (3, 4), np.float64, ("time", "state"))
    for lo in range(0, 7, 3):  # rows as a stream appends them
        w.resize((min(lo + 3, 7), 10))
        w.write((lo, 0), value[lo:lo + 3])
    _zarr_written(tmp_path / "b", value, (3, 4), ("time", "state"))
    _assert_same_store(tmp_path / "a", tmp_path / "b")
    with pytest.raises(ValueError, match="whole chunks"):
        w.write((1, 0), value[1:4])
    with pytest.raises(TypeError):
        ArrayWriter(tmp_path / "c", (2,), (2,), object, ("agent",))


def test_a_group_is_read_by_zarr_and_xarray(tmp_path):
    write_group(tmp_path / "g", {"scenario": "x", "n": 3})
    write_array(tmp_path / "g" / "time", np.linspace(0, 1, 5), (128,), ("time",))
    write_array(tmp_path / "g" / "x", np.ones((5, 3)), (128, 1024), ("time", "state"))
    group = zarr.open_group(str(tmp_path / "g"), mode="r", zarr_format=3)
    assert dict(group.attrs) == {"scenario": "x", "n": 3} and sorted(group.array_keys()) == ["time", "x"]
    xr = pytest.importorskip("xarray")
    ds = xr.open_zarr(str(tmp_path / "g"), consolidated=False)
    assert ds["x"].dims == ("time", "state") and float(ds["x"].sum()) == 15.0


@pytest.mark.parametrize("spec,sets,save", [("robots.yaml", None, "all"), ("rooms.yaml", {"N": 40}, "all"),
                                            ("rooms.yaml", {"N": 40}, "x,rho@3..7")])
def test_a_held_run_publishes_the_store_of_a_streamed_run(tmp_path, spec, sets, save):
    """Under HELD_BYTES a run never opens zarr; forced to stream from its first chunk, it
    writes the same published store, file for file, and the same verdict."""
    from stlagc_cli.limits import Limits
    from stlagc_cli.run import RunOptions, run

    held = run(SPECS / spec, sets, RunOptions(out=tmp_path / "held", save=save))
    streamed = run(SPECS / spec, sets, RunOptions(out=tmp_path / "streamed", save=save, limits=Limits(held_bytes=0)))
    _assert_same_store(tmp_path / "held" / "trajectory.zarr", tmp_path / "streamed" / "trajectory.zarr")
    strip = lambda v: {**v, "summary": {**v["summary"], "solver": {  # noqa: E731
        k: x for k, x in v["summary"]["solver"].items() if k not in ("wall_time_s", "phases_s")}}}
    assert strip(held.verdict) == strip(streamed.verdict)
    assert isinstance(held.simulation.rho_exact, np.ndarray) == (save == "all")
    if save == "all":
        np.testing.assert_array_equal(held.simulation.x, np.asarray(streamed.simulation.x[...]))


_ARROW_VALUES = st.one_of(
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=30).map(lambda v: np.array(v, float)),
    st.lists(st.integers(-2**62, 2**62), max_size=30).map(lambda v: np.array(v, np.int64)),
    st.lists(st.integers(-2**31, 2**31 - 1), max_size=30).map(lambda v: np.array(v, np.int32)),
    st.lists(st.booleans(), max_size=30).map(lambda v: np.array(v, bool)),
    st.lists(st.one_of(st.none(), st.sampled_from(["a", "rule 1", "é", ""]), st.text(max_size=5)),
             max_size=30).map(lambda v: np.array(v, dtype=object)),
    st.lists(st.text(max_size=4), max_size=10))


@settings(max_examples=80, deadline=None)
@given(_ARROW_VALUES)
@example(["\x00"])  # found by hypothesis: numpy's fixed-width texts dropped the trailing NUL
def test_arrow_columns_from_buffers_equal_pyarrow_array(values):
    pa = pytest.importorskip("pyarrow")
    from stlagc_cli.outputs.store import arrow_column

    got, want = arrow_column(values), pa.array(values)
    assert got.type == want.type
    assert got.to_pylist() == want.to_pylist() or (  # NaN != NaN: compare where both are numbers
        got.type == pa.float64() and np.array_equal(got.to_numpy(zero_copy_only=False),
                                                    want.to_numpy(zero_copy_only=False), equal_nan=True))
    got.validate(full=True)


def test_a_small_run_writes_its_directory_without_importing_zarr_or_pandas(tmp_path):
    """What a 1000-room process saved (0.2 s zarr, 0.3 s pandas through pyarrow.array, 0.06 s
    pyarrow.compute through a dictionary array's cast)."""
    import subprocess
    import sys

    code = ("import sys; from stlagc_cli.run import RunOptions, run; "
            f"r = run({str(SPECS / 'rooms.yaml')!r}, {{'N': 30}}, RunOptions(out={str(tmp_path / 'o')!r})); "
            "assert r.success; print(sorted(m for m in ('zarr', 'pandas', 'pyarrow', 'pyarrow.compute') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["['pyarrow']"]
    group = zarr.open_group(str(tmp_path / "o" / "trajectory.zarr"), mode="r", zarr_format=3)
    assert group["x"].shape == (group.attrs["samples"], 30)
