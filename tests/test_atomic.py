"""The one file writer (``stlagc_cli.atomic``): all or nothing, durable, used by every command.

A failure at any point of a write (in the writer, at the rename, by Ctrl-C) must leave
the target as it was (absent, or the complete previous file) and no temporary file.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stlagc_cli import atomic
from stlagc_cli.atomic import write_atomic, write_bytes_atomic, write_text_atomic
from stlagc_cli.cli import app
from typer.testing import CliRunner

SPECS = Path(__file__).resolve().parents[1] / "specs"


class DiskFull(OSError):
    pass


def _half_then_fail(fh):
    fh.write(b'{"summary": {"satisfied": ')  # half a file ...
    raise DiskFull("disk full")  # ... and the write fails


def test_writes_and_replaces(tmp_path):
    path = tmp_path / "a.json"
    write_bytes_atomic(path, b"one")
    write_text_atomic(path, "two \u00e9\n")
    assert path.read_bytes() == "two \u00e9\n".encode("utf-8")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json"]


@pytest.mark.parametrize("existing", [None, b"the complete old file"])
@pytest.mark.parametrize("failure", [DiskFull, KeyboardInterrupt])
def test_failure_mid_write_leaves_no_temp_and_no_half_file(tmp_path, existing, failure):
    path = tmp_path / "verdict.json"
    if existing is not None:
        path.write_bytes(existing)

    def writer(fh):
        fh.write(b"half")
        raise failure("stop")

    with pytest.raises(failure):
        write_atomic(path, writer)
    assert [p.name for p in tmp_path.iterdir()] == ([] if existing is None else ["verdict.json"])
    if existing is not None:
        assert path.read_bytes() == existing


def test_failure_at_the_rename(tmp_path, monkeypatch):
    path = tmp_path / "report.html"
    path.write_bytes(b"old")

    def no_rename(src, dst):
        raise PermissionError("rename refused")

    monkeypatch.setattr(atomic.os, "replace", no_rename)
    with pytest.raises(PermissionError):
        write_bytes_atomic(path, b"new")
    assert path.read_bytes() == b"old" and [p.name for p in tmp_path.iterdir()] == ["report.html"]


@settings(max_examples=60, deadline=None)
@given(old=st.one_of(st.none(), st.binary(max_size=300)), chunks=st.lists(st.binary(max_size=200), max_size=6),
       fail_after=st.integers(0, 6))
def test_any_failure_point_keeps_the_old_file(tmp_path_factory, old, chunks, fail_after):
    """Property: whatever was written before the failure, the target is exactly the old file."""
    d = tmp_path_factory.mktemp("w")
    path = d / "f.bin"
    if old is not None:
        path.write_bytes(old)

    def writer(fh):
        for k, chunk in enumerate(chunks):
            if k == fail_after:
                raise DiskFull("disk full")
            fh.write(chunk)
        if fail_after >= len(chunks):
            raise DiskFull("disk full at the end")

    with pytest.raises(DiskFull):
        write_atomic(path, writer)
    assert sorted(p.name for p in d.iterdir()) == ([] if old is None else ["f.bin"])
    if old is not None:
        assert path.read_bytes() == old


@settings(max_examples=30, deadline=None)
@given(data=st.binary(max_size=2000))
def test_success_writes_exactly_the_bytes(tmp_path_factory, data):
    d = tmp_path_factory.mktemp("ok")
    write_bytes_atomic(d / "f.bin", data)
    assert (d / "f.bin").read_bytes() == data and [p.name for p in d.iterdir()] == ["f.bin"]


def test_file_and_directory_are_fsynced(tmp_path, monkeypatch):
    kinds = []
    real = os.fsync

    def spy(fd):
        kinds.append("dir" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file")
        real(fd)

    monkeypatch.setattr(atomic.os, "fsync", spy)
    write_bytes_atomic(tmp_path / "x", b"data")
    assert kinds == ["file", "dir"] if os.name == "posix" else kinds == ["file"]


def test_permissions_like_open(tmp_path):
    """A new file gets 0o666 & ~umask (not mkstemp's 0o600); a replaced one keeps its mode."""
    new = tmp_path / "new.html"
    write_bytes_atomic(new, b"x")
    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(new.stat().st_mode) == 0o666 & ~mask
    kept = tmp_path / "kept.py"
    kept.write_bytes(b"old")
    os.chmod(kept, 0o750)
    write_bytes_atomic(kept, b"new")
    assert stat.S_IMODE(kept.stat().st_mode) == 0o750 and kept.read_bytes() == b"new"


def test_missing_directory_and_wrong_type_create_nothing(tmp_path):
    with pytest.raises(FileNotFoundError):
        write_bytes_atomic(tmp_path / "no" / "f", b"x")
    with pytest.raises(TypeError):
        write_text_atomic(tmp_path / "f", b"bytes, not text")  # type: ignore[arg-type]
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- every writer uses it
def _refuse_renames(monkeypatch):
    def no_rename(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(atomic.os, "replace", no_rename)


def _only(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.rglob("*"))


def test_report_emit_and_results_go_through_the_writer(tmp_path, monkeypatch):
    """With renames failing, each command fails with a diagnostic (exit 2, 4 for a results
    directory on a full disk), leaving no file behind."""
    runner = CliRunner()
    _refuse_renames(monkeypatch)
    spec = str(SPECS / "example1.yaml")
    for args, where in ((["compile", spec, "--emit", str(tmp_path / "sim.py")], tmp_path),
                        (["report", spec, "--no-simulate", "-o", str(tmp_path / "r" / "report.html")], tmp_path / "r"),
                        (["simulate", spec, "--out", str(tmp_path / "out")], tmp_path / "out")):
        res = runner.invoke(app, args)
        # a full disk while writing a results directory is its own error, exit 4 (README)
        code, exit_code = ("disk-full", 4) if args[0] == "simulate" else ("file-unwritable", 2)
        assert res.exit_code == exit_code, (args, res.output)
        assert f"[{code}]" in res.output and "No space left on device" in res.output, res.output
        assert "internal error" not in res.output and "Traceback" not in res.output
        leftovers = [n for n in _only(where) if n not in ("r", "out")]
        assert leftovers == [], (args, leftovers)
