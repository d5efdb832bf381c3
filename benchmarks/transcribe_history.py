"""One-off: the hand-pasted history of ``BENCHMARKS.md`` (as of commit ``SOURCE_COMMIT``) turned
into records and section texts, mechanically, so that no figure is retyped.

``python benchmarks/transcribe_history.py`` reads ``BENCHMARKS.md`` at ``SOURCE_COMMIT``
(``git show``), splits it at its ``## `` headings into sections, and

- writes every markdown table as one record (format ``stlagc-bench 1``, see ``_record.py``):
  ``benchmarks/records/<benchmark>/<date>-<commit or "history">-s<NN>t<M>.json``; a cell that
  is a plain number (``1,000``, ``0.069``, ``2.9e-05``) is kept as a JSON number, with the
  column's format (the first of ``CANDIDATE_FORMATS`` that prints most of the column's cells
  back exactly) or, where that does not print it back, a format of its own
  (``layout.cell_formats``); any other cell (``5/5``, ``0.88 (0.85-1.07)``) is kept as its
  text, an empty one as null. The record carries the column order, alignments and formats
  (``layout``), and the script checks that ``tables.py`` prints each table back character
  for character;
- writes the section's prose as ``benchmarks/sections/<NN>-<slug>.md``, each table replaced by
  a ``{{table <record>#table}}`` line and, at its end, a ``{{runs <benchmark>}}`` line for the
  runs the section's scripts record from now on.

It also converts the issue-26 runs' own output (``bench_cvode.py --json``:
``benchmarks/bench_cvode*.json``, ``CVODE_JSON``) into ``bench_cvode`` records, every
solver run a row with its phases, unrounded, so that the figures the CVODE section's prose
quotes (where the time went) are in a record too.

The date, machine, command and commit of each table are not figures: ``META`` below states
them as the section's text does (where the text names no commit, ``commit`` is null). The
script is kept as the provenance of the transcribed records; running it again rewrites the
same files.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _record import FORMAT, ROOT  # noqa: E402
from tables import SECTIONS, parse_cells, render_table  # noqa: E402

SOURCE_COMMIT = "825cf0a"
RECORDS = ROOT / "benchmarks" / "records"

XEON = {"description": "the project's 2-core x86_64 sandbox, an Intel Xeon (2026-12-13 to 2026-12-15), 24 GiB, "
                       "no GPU, Debian 12, Python 3.11.7, numpy 2.4.6, scipy 1.17.1, Chromium 156", "cores": 2}
EPYC23 = {"description": "a 2-vCPU AMD EPYC (family 23, 1 thread per core; 2.5-2.9x slower at a simulation than the "
                         "Xeon), 2026-12-18 and 2026-12-19", "cores": 2}
EPYC_FAST = {"description": "a faster 2-vCPU AMD EPYC (2026-12-20)", "cores": 2}
EPYC_VM = {"description": "the 2-core AMD EPYC VM, shared with other jobs (2026-12-22)", "cores": 2}
EPYC25 = {"description": "2 vCPUs, AMD EPYC (family 25, model 1), 1 thread per core, 32 MiB L3, 23 GiB RAM, shared "
                         "(load average 7-10); scikit-sundae 1.2.0 (SUNDIALS 7.9), scipy 1.17.1, numpy 2.4.6",
          "cores": 2}
XEON_DAYS = "2026-12-13..2026-12-15"  # the Xeon's days, for a section that states no date

SWEEP = "python benchmarks/bench_sweep.py --samples 200 --shell-samples 200 --rounds 4"
# (section, table) -> benchmark, date, machine, command, commit, notes: as the section's text states them
META: dict[tuple[int, int], dict] = {
    (1, 1): dict(benchmark="layout_issue8", date="2026-12-15", machine=XEON, commit=None,
                 command="the rows' commands as whole processes, timed 5 times each, alternating the new code (A) "
                         "and d3acf91 (B)", notes="B = d3acf91, the last commit before the refactor; loaded machine"),
    (2, 1): dict(benchmark="bench_check", date=XEON_DAYS, machine=XEON, commit=None,
                 command="python benchmarks/bench_check.py", notes="date not stated: the Xeon's days"),
    (3, 1): dict(benchmark="bench_startup", date="2026-12-15", machine=XEON, commit=None,
                 command="python benchmarks/bench_startup.py --runs 15 --baseline DIR",
                 notes="before = b2eb003 checked out in DIR; load average 9 on 2 cores"),
    (4, 1): dict(benchmark="bench_simulate", date="2026-12-13..2026-12-15", machine=XEON, commit=None,
                 command="python benchmarks/bench_simulate.py",
                 notes="robots and rooms N = 1000 rows: 2026-12-15 15:38 UTC, 7ecb982 and the sampling block rule "
                       "after it; the larger rooms rows: 2026-12-13"),
    (5, 1): dict(benchmark="input_limits_issue9", date="2026-12-15", machine=XEON, commit=None,
                 command="stlagc simulate specs/rooms.yaml (N = 1000), by hand, with the rows' input limits",
                 notes="shared sandbox while ~8 engineers ran tests"),
    (6, 1): dict(benchmark="bench_report", date=XEON_DAYS, machine=XEON, commit=None,
                 command="python benchmarks/bench_report.py --results out/rooms out/rooms100k",
                 notes="date not stated: the Xeon's days"),
    (6, 2): dict(benchmark="bench_report", date="2026-12-15", machine=XEON, commit=None,
                 command="/usr/bin/time stlagc report DIR -o x.html; render by benchmarks/bench_report.py"),
    (7, 1): dict(benchmark="bench_sweep", date="2026-12-20", machine=EPYC_FAST, commit="6253bf5",
                 command=SWEEP + " [--pair]", notes="rows 12:49-13:08 and 13:22-13:44 UTC"),
    (7, 2): dict(benchmark="bench_worker_pair", date="2026-12-20", machine=EPYC_FAST, commit=None,
                 command="python benchmarks/bench_worker_pair.py --repeats 4",
                 notes="second row: the same design as an ad-hoc script"),
    (7, 3): dict(benchmark="bench_float_rows", date="2026-12-19", machine=EPYC23, commit="b1f0840",
                 command="python benchmarks/bench_float_rows.py"),
    (7, 4): dict(benchmark="bench_sweep", date="2026-12-19", machine=EPYC23, commit="b1f0840",
                 command="8 robots samples in process, stats['phases_s']", notes="first row 677c321"),
    (7, 5): dict(benchmark="bench_sweep", date="2026-12-19", machine=EPYC23, commit="990baef, fbb02e3",
                 command=SWEEP),
    (7, 6): dict(benchmark="bench_sweep", date="2026-12-18", machine=EPYC23, commit="bc5e9f3", command=SWEEP),
    (7, 7): dict(benchmark="bench_sweep", date="2026-12-15", machine=XEON, commit="7643c20, c08a35c", command=SWEEP),
    (7, 8): dict(benchmark="bench_sweep", date="2026-12-15", machine=XEON, commit=None,
                 command="python benchmarks/bench_sweep.py --samples 200 --shell-samples 200 [--rounds 4]",
                 notes="the first run's shell loop on b064fc8, the rest on the code of that stop"),
    (7, 9): dict(benchmark="campaign_findings", date="2026-12-15", machine=XEON, commit=None,
                 command="stlagc sweep specs/robots.yaml --samples 60 --falsify --workers 2; "
                         "stlagc sweep specs/rooms.yaml --samples 16 --falsify --workers 2",
                 notes="machine loaded: the sample times are 3-5x the idle figures"),
    (8, 1): dict(benchmark="bench_verify", date=XEON_DAYS, machine=XEON, commit=None,
                 command="python benchmarks/bench_verify.py --sizes 1000 100000",
                 notes="date not stated: the Xeon's days"),
    (9, 1): dict(benchmark="bench_scale", date="2026-12-15", machine=XEON, commit="9022f8d",
                 command="python benchmarks/bench_scale.py --sizes 1000 10000 100000 1000000",
                 notes="09:24-10:45 UTC, load average 1.1-1.5"),
    (9, 2): dict(benchmark="bench_scale", date="2026-12-15", machine=XEON, commit="8318940, 04d2b4f, 9022f8d, e88320a",
                 command="python benchmarks/bench_scale.py --sizes 100000 1000000 at each column's commit"),
    (9, 3): dict(benchmark="bench_scale", date="2026-12-15", machine=XEON, commit="7ecb982",
                 command="stlagc simulate SPEC --out D, whole process, paired with 8318940, 7 runs each",
                 notes="15:10-15:14 UTC"),
    (9, 4): dict(benchmark="bench_scale", date="2026-12-15", machine=XEON, commit="b064fc8",
                 command="stlagc simulate SPEC --out D, whole process, paired with 8318940, 5 runs each",
                 notes="12:20 UTC"),
    (10, 1): dict(benchmark="bench_refine", date="2026-12-22", machine=EPYC_VM, commit=None,
                  command="OMP_NUM_THREADS=1 python benchmarks/bench_refine.py --repeat 7 --cpu",
                  notes="load average 7-8"),
    (11, 1): dict(benchmark="bench_ledger", date="2026-12-22", machine=EPYC_VM, commit=None,
                  command="python benchmarks/bench_ledger.py --cpu --large", notes="load average 5-6"),
    (12, 1): dict(benchmark="bench_sampled", date="2026-12-22", machine=EPYC_VM, commit=None,
                  command="python benchmarks/bench_sampled.py --N 100000", notes="load average 6-8"),
    (12, 2): dict(benchmark="bench_sampled", date="2026-12-22", machine=EPYC_VM, commit=None,
                  command="OPENBLAS_NUM_THREADS=1 python benchmarks/bench_sampled.py --N 100000"),
    (13, 1): dict(benchmark="bench_cvode", date="2026-12-22", machine=EPYC25, commit=None,
                  command="python benchmarks/bench_cvode.py --json benchmarks/bench_cvode.json",
                  notes="16:42-16:52 UTC; the last rows: --cases rooms10000_valve (bench_cvode_valve10k.json), "
                        "--cases rooms3000_valve (bench_cvode_valve3k.json), the 10^4-valve reference "
                        "(bench_cvode_valve10k_reference.json)"),
    (14, 1): dict(benchmark="check_sampled_policy", date="2026-12-22", machine=EPYC_VM, commit=None,
                  command="stlagc check specs/rooms.yaml --set N=..., two runs each, same process"),
    (15, 1): dict(benchmark="bench_deploy", date="2026-12-22", machine=EPYC_VM, commit=None,
                  command="python benchmarks/bench_deploy.py --rooms 50", notes="load average 3-6"),
}
# benchmarks whose future runs a section shows (its {{runs}} lines), besides those of its tables
RUNS = {1: ["bench_memory_loop"], 7: ["bench_worker_pair", "bench_float_rows"]}

CANDIDATE_FORMATS = ["d", ",d", *(f".{n}f" for n in range(7)), *(f",.{n}f" for n in range(4)),
                     *(f".{n}g" for n in range(1, 8)), *(f".{n}e" for n in range(5))]
NUMBER = re.compile(r"-?(\d{1,3}(,\d{3})+|\d+)(\.\d+)?([eE][-+]?\d+)?")


def _number(text: str) -> int | float | None:
    if not NUMBER.fullmatch(text):
        return None
    plain = text.replace(",", "")
    return int(plain) if re.fullmatch(r"-?\d+", plain) else float(plain)


def _format_column(texts: list[str]) -> str | None:
    """The candidate format that prints the most of a column's numeric cells back exactly."""
    numbers = [(t, _number(t)) for t in texts if _number(t) is not None]
    best, hits = None, 0
    for spec in CANDIDATE_FORMATS:
        n = 0
        for text, value in numbers:
            try:
                n += format(value, spec) == text
            except ValueError:
                pass
        if n > hits:
            best, hits = spec, n
    return best


def transcribe_table(lines: list[str]) -> tuple[list[dict], dict]:
    """A markdown table's rows (column -> number or text) and its layout."""
    header, align, *body = [parse_cells(line.strip()) for line in lines]
    if len(set(header)) != len(header):
        raise SystemExit(f"duplicate column names: {header}")
    formats = {}
    for j, column in enumerate(header):
        spec = _format_column([row[j] for row in body])
        if spec:
            formats[column] = spec
    rows, cell_formats = [], {}
    for i, cells in enumerate(body):
        row: dict = {}
        for column, text in zip(header, cells, strict=True):
            value = _number(text)
            spec = formats.get(column)
            if value is not None and not (spec and format(value, spec) == text):
                spec = next((c for c in CANDIDATE_FORMATS if _prints(value, c, text)), None)
                if spec:  # this cell's own format: the column's does not print it back
                    cell_formats.setdefault(str(i), {})[column] = spec
            row[column] = None if text == "" else value if value is not None and spec else text
        rows.append(row)
    layout = {"columns": header, "align": align, "formats": formats}
    if cell_formats:
        layout["cell_formats"] = cell_formats
    return rows, layout


def _prints(value: int | float, spec: str, text: str) -> bool:
    try:
        return format(value, spec) == text
    except ValueError:
        return False


CVODE_JSON = {  # file -> the command the CVODE section says wrote it
    "bench_cvode.json": "python benchmarks/bench_cvode.py --json benchmarks/bench_cvode.json",
    "bench_cvode_valve10k.json": "python benchmarks/bench_cvode.py --cases rooms10000_valve "
                                 "--json benchmarks/bench_cvode_valve10k.json",
    "bench_cvode_valve3k.json": "python benchmarks/bench_cvode.py --cases rooms3000_valve "
                                "--json benchmarks/bench_cvode_valve3k.json",
    "bench_cvode_valve10k_reference.json": "the rooms10000_valve case by CVODE at rtol 1e-10 / atol 1e-12 "
                                           "(benchmarks/bench_cvode_valve10k_reference.json)",
}
CVODE_FORMATS = {"wall_s": ".3f", "peak_mib": ".0f", "min_robustness": ".7f",
                 **{f"{p}_s": ".2f" for p in ("rhs", "jacobian", "lu", "linear_solves", "samples", "writing",
                                              "waiting", "other")}}


def _cvode_row(case: str, states: int | None, run: dict) -> dict:
    row = {"case": case, "states": states}
    for key, value in run.items():
        if key == "phases_s":
            row.update({f"{p}_s": v for p, v in value.items()})
        else:
            row[key] = value
    return row


def convert_cvode(commit: str) -> None:
    for file, command in CVODE_JSON.items():
        data = json.loads(subprocess.run(["git", "show", f"{SOURCE_COMMIT}:benchmarks/{file}"], cwd=ROOT,
                                         capture_output=True, text=True, check=True).stdout)
        if "results" in data:
            runs = [_cvode_row(r["case"], r["states"], run) for r in data["results"] for run in r["runs"]]
            refs = [_cvode_row(r["case"], r["states"], dict(r["reference"], ref_rtol=r["ref_rtol"]))
                    for r in data["results"] if r.get("reference")]
            date = data["date"].replace(" UTC", ":00Z").replace(" ", "T")
        else:
            runs, refs, date = [_cvode_row(data.pop("case"), None, dict(data, solver="CVODE"))], [], "2026-12-22"
        tables = {"runs": runs, **({"references": refs} if refs else {})}
        record = {"format": FORMAT, "benchmark": "bench_cvode", "commit": None, "dirty": None, "date": date,
                  "machine": EPYC25, "command": command, "tables": tables,
                  "layout": {name: {"formats": CVODE_FORMATS} for name in tables},
                  "notes": "each solver's best run; its phases in s", "source": f"transcribed from benchmarks/{file} "
                                                                               f"at {commit} (the script's --json)"}
        name = f"bench_cvode/{date[:10].replace('-', '')}-history-{file.removesuffix('.json')}.json"
        (RECORDS / name).write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")


def main() -> None:
    text = subprocess.run(["git", "show", f"{SOURCE_COMMIT}:BENCHMARKS.md"], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout
    commit = subprocess.run(["git", "rev-parse", SOURCE_COMMIT], cwd=ROOT, capture_output=True, text=True,
                            check=True).stdout.strip()
    sections = re.split(r"(?m)^(?=## )", text)
    SECTIONS.mkdir(exist_ok=True)
    for path in SECTIONS.glob("*.md"):  # its own texts only: a section added since (16-...) stays
        if int(path.name[:2]) < len(sections):
            path.unlink()
    used = set()
    for s, section in enumerate(sections):
        heading = section.splitlines()[0]
        slug = "intro" if s == 0 else re.sub(r"[^a-z0-9]+", "-", heading[3:].split("—")[0].lower())[:48].strip("-")
        out, lines, t, benchmarks = [], section.split("\n"), 0, list(RUNS.get(s, []))
        i = 0
        while i < len(lines):
            if not re.match(r"\s*\|", lines[i]):
                out.append(lines[i])
                i += 1
                continue
            j = i
            while j < len(lines) and re.match(r"\s*\|", lines[j]):
                j += 1
            t += 1
            meta = dict(META[(s, t)])
            used.add((s, t))
            rows, layout = transcribe_table(lines[i:j])
            indent = lines[i][: len(lines[i]) - len(lines[i].lstrip())]
            if render_table(rows, layout, indent) != lines[i:j]:
                raise SystemExit(f"section {s} table {t} does not print back as it was")
            day = meta["date"][:10].replace("-", "")
            short = (meta["commit"] or "history").split(",")[0][:7]
            name = f"{meta['benchmark']}/{day}-{short}-s{s:02d}t{t}.json"
            record = {"format": FORMAT, "benchmark": meta["benchmark"], "commit": meta["commit"], "dirty": None,
                      "date": meta["date"], "machine": meta["machine"], "command": meta["command"],
                      "tables": {"table": rows}, "layout": {"table": layout}, "notes": meta.get("notes", ""),
                      "source": f"transcribed from BENCHMARKS.md at {commit}"}
            (RECORDS / meta["benchmark"]).mkdir(parents=True, exist_ok=True)
            (RECORDS / name).write_text(json.dumps(record, indent=1, ensure_ascii=False) + "\n", encoding="utf-8")
            out.append(f"{indent}{{{{table {name}#table}}}}")
            if meta["benchmark"].startswith("bench_") and meta["benchmark"] not in benchmarks:
                benchmarks.append(meta["benchmark"])
            i = j
        body = "\n".join(out)
        if benchmarks:  # before the blank line that ends the section (an empty {{runs}} line prints nothing)
            last = s + 1 == len(sections)
            runs = "".join(f"{{{{runs {b}}}}}\n" for b in benchmarks)
            body = body.rstrip("\n") + "\n" + runs + ("" if last else "\n")
        (SECTIONS / f"{s:02d}-{slug}.md").write_text(body, encoding="utf-8")
    convert_cvode(commit)
    missing = set(META) - used
    if missing:
        raise SystemExit(f"META names tables that are not there: {sorted(missing)}")


if __name__ == "__main__":
    main()
