"""Start-up: the LALR parser is built once per machine and loaded from the user's cache
afterwards (``stlagc_cli.language.grammar``), and ``stlagc check`` imports no more than it
needs. A cache that cannot be written or read only costs time, never a failure."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from lark import Lark, UnexpectedInput

from stlagc_cli.language import grammar
from stlagc_cli.language.grammar import cache_directory, cached_parser, grammar_text

ROOT = Path(__file__).resolve().parents[1]
OPTIONS = dict(parser="lalr", lexer="contextual", propagate_positions=True, start=["task", "expr"],
               maybe_placeholders=False)

# valid and invalid texts for both start symbols; the invalid ones exercise the error path
# (expected terminals, interactive parser) that the diagnostics are built from
TEXTS = [("task", "G[0,10] (norm(x[1] - x[2]) <= 3)"), ("task", "F[0,5] G[10,20] (abs(T[i] - T[i+2]) <= 2)"),
         ("task", "F[0, 40] G[0, 20] (p[1] >= 0 and not (p[2] > 3))"), ("expr", "-a * (b + c[k % N]) ^ 2"),
         ("task", "G[0,10] (x <= 3) or (y >= 2)"), ("task", "G[0,10 (x <= 3)"), ("expr", "a + * b"),
         ("task", "G[0,10] (x <= 3"), ("expr", "a ++ b"), ("task", "")]


def _outcome(parser: Lark, start: str, text: str):
    try:
        tree = parser.parse(text, start=start)
        # positions too: every diagnostic's span comes from them (propagate_positions)
        return ("tree", tree, [(t.data, t.meta.line, t.meta.column, t.meta.end_line, t.meta.end_column)
                               for t in tree.iter_subtrees() if not t.meta.empty])
    except UnexpectedInput as exc:
        ip = parser.parse_interactive(text, start=start)
        fed = []
        try:
            for tok in ip.iter_parse():
                fed.append((tok.type, tok.start_pos))
        except UnexpectedInput:
            pass
        return ("error", type(exc).__name__, exc.line, exc.column, sorted(getattr(exc, "expected", ()) or ()),
                fed, sorted(ip.accepts()))


@pytest.fixture
def cache_dir(tmp_path, monkeypatch) -> Path:
    d = tmp_path / "cache"
    monkeypatch.setenv("STLAGC_CACHE_DIR", str(d))
    return d


def test_built_once_then_loaded_and_identical(cache_dir, monkeypatch):
    fresh = Lark(grammar_text("stl.lark"), **OPTIONS)
    first = cached_parser("stl.lark", **OPTIONS)
    files = list(cache_dir.iterdir())
    assert len(files) == 1 and files[0].name.startswith("stl-") and files[0].suffix == ".lark"
    before = files[0].stat().st_mtime_ns

    def no_build(*args, **kwargs):
        raise AssertionError("the parser was built although the cache holds it")

    monkeypatch.setattr(grammar.lark, "Lark", type("NoBuild", (Lark,), {"__init__": no_build}))
    loaded = cached_parser("stl.lark", **OPTIONS)
    assert list(cache_dir.iterdir()) == files and files[0].stat().st_mtime_ns == before
    for start, text in TEXTS:
        expected = _outcome(fresh, start, text)
        assert _outcome(first, start, text) == expected, text
        assert _outcome(loaded, start, text) == expected, text
    terminals = [(t.name, t.pattern.type, t.pattern.value, t.priority) for t in fresh.terminals]
    assert [(t.name, t.pattern.type, t.pattern.value, t.priority) for t in loaded.terminals] == terminals


def test_options_and_grammar_are_part_of_the_key(cache_dir, monkeypatch):
    cached_parser("stl.lark", **OPTIONS)
    cached_parser("stl.lark", **{**OPTIONS, "propagate_positions": False})
    assert len(list(cache_dir.iterdir())) == 2
    edited = grammar_text("stl.lark") + "\n// an edit\n"
    monkeypatch.setattr(grammar, "grammar_text", lambda name: edited)
    cached_parser("stl.lark", **OPTIONS)
    assert len(list(cache_dir.iterdir())) == 3  # an edited grammar never loads the old tables


def test_corrupt_cache_file_is_rebuilt_and_replaced(cache_dir):
    cached_parser("stl.lark", **OPTIONS)
    (path,) = cache_dir.iterdir()
    good = path.read_bytes()
    path.write_bytes(good[: len(good) // 2])  # e.g. a disk that filled up under another tool
    parser = cached_parser("stl.lark", **OPTIONS)
    assert _outcome(parser, *TEXTS[0])[0] == "tree"
    assert [p.name for p in cache_dir.iterdir()] == [path.name]
    with path.open("rb") as fh:  # replaced by a complete file (pickles of two builds may differ in order)
        assert _outcome(Lark.load(fh), *TEXTS[0]) == _outcome(parser, *TEXTS[0])


def test_unwritable_cache_directory_still_parses(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("STLAGC_CACHE_DIR", str(blocker / "stlagc"))  # mkdir fails (even as root)
    parser = cached_parser("stl.lark", **OPTIONS)
    assert _outcome(parser, *TEXTS[0])[0] == "tree"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_cache_location(monkeypatch, tmp_path):
    monkeypatch.setenv("STLAGC_CACHE_DIR", "")
    assert cache_directory() is None  # turned off
    monkeypatch.delenv("STLAGC_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache_directory() == tmp_path / "stlagc"
    monkeypatch.setenv("XDG_CACHE_HOME", "relative/path")  # the XDG spec: ignore a relative value
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert cache_directory() == tmp_path / "home" / ".cache" / "stlagc"


def test_cache_off_writes_nothing(monkeypatch, tmp_path):
    monkeypatch.setenv("STLAGC_CACHE_DIR", "")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert _outcome(cached_parser("stl.lark", **OPTIONS), *TEXTS[0])[0] == "tree"
    assert list(tmp_path.iterdir()) == []


# ----------------------------------------------------------------------------- whole processes
def _stlagc(args: list[str], env_extra: dict[str, str], code: str | None = None) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""), **env_extra)
    script = code or "from stlagc_cli.cli import main; main()"
    return subprocess.run([sys.executable, "-c", script, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=120)


def test_check_process_cold_then_warm_cache(tmp_path):
    env = {"STLAGC_CACHE_DIR": str(tmp_path / "c")}
    cold = _stlagc(["check", "specs/example1.yaml"], env)
    assert cold.returncode == 0, cold.stderr
    assert len(list((tmp_path / "c").iterdir())) == 1
    warm = _stlagc(["check", "specs/example1.yaml"], env)
    assert warm.returncode == 0, warm.stderr
    strip = lambda s: s.rsplit("checked in", 1)[0]  # noqa: E731  the timing differs
    assert strip(warm.stdout) == strip(cold.stdout) and warm.stderr == cold.stderr == ""


def test_check_process_with_read_only_cache_location(tmp_path):
    blocker = tmp_path / "f"
    blocker.write_text("")
    res = _stlagc(["check", "specs/example1.yaml"], {"STLAGC_CACHE_DIR": str(blocker / "x")})
    assert res.returncode == 0 and res.stderr == "", res.stderr


PROBE = """
import sys
from stlagc_cli.cli import main
try:
    main()
except SystemExit as exc:
    code = exc.code
print("LOADED", *sorted(m for m in ("scipy.optimize", "scipy.integrate", "stlagc_cli.emit",
                                    "stlagc_cli.report", "stlagc_cli.simulation.integrate") if m in sys.modules))
"""


def test_check_imports_no_optimiser_no_simulator(tmp_path):
    """Every shipped task has a closed-form rho_opt: ``check`` needs neither scipy.optimize nor
    the simulator, and imports neither (each costs a noticeable part of a 0.6 s process)."""
    res = _stlagc(["check", "specs/example1.yaml"], {"STLAGC_CACHE_DIR": str(tmp_path)}, PROBE)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == "LOADED", res.stdout


def test_report_of_a_results_directory_imports_no_checker(tmp_path):
    out = tmp_path / "run"
    res = _stlagc(["simulate", "specs/example1.yaml", "--out", str(out)], {"STLAGC_CACHE_DIR": str(tmp_path)})
    assert res.returncode == 0, res.stderr
    res = _stlagc(["report", str(out), "-o", str(tmp_path / "r.html")], {"STLAGC_CACHE_DIR": str(tmp_path)}, PROBE)
    assert res.returncode == 0, res.stderr
    assert res.stdout.splitlines()[-1] == "LOADED stlagc_cli.report", res.stdout
    assert "scipy.sparse" not in res.stdout
