"""The one-file HTML report of a campaign directory (``stlagc report DIR`` on a ``stlagc sweep`` output).

A campaign directory holds ``summary.json`` and ``runs.parquet`` (and, after ``--falsify``,
``falsify.parquet``). The page shows the satisfaction rate and its 95 % interval, a
histogram of the smallest robustness, its scatter against each sampled dimension (the
``MAX_SCATTERS`` most influential, ranked by |Spearman correlation|), the table of the worst
samples with the command that reproduces each, and the falsifier's progress curve. Same
primitives (``svg.Axes``) and stylesheet as the run report; no script, font or image from
any other host.
"""

from __future__ import annotations

import dataclasses
import json
import math
from html import escape
from pathlib import Path

import numpy as np

from .. import __version__
from .page import CSP, asset
from .svg import Axes, palette

SUMMARY, RUNS, FALSIFY = "summary.json", "runs.parquet", "falsify.parquet"
MAX_SCATTERS = 6
OK, BAD, NEUTRAL = "#59a14f", "#e15759", "#4e79a7"


def is_campaign_dir(path: str | Path) -> bool:
    """Whether ``path`` is the output directory of ``stlagc sweep`` (summary.json + runs.parquet)."""
    p = Path(path)
    return p.is_dir() and (p / SUMMARY).is_file() and (p / RUNS).is_file()


@dataclasses.dataclass(frozen=True)
class CampaignReport:
    """A campaign report written by :func:`write_campaign_report` (``size`` in bytes)."""

    path: Path
    size: int
    summary: dict

    @property
    def success(self) -> bool:
        """Every sample satisfied every task, and the falsifier found no violation."""
        fals = self.summary.get("falsification") or {}
        return self.summary["satisfied"] == self.summary["samples"] and not fals.get("violation_found")


def _columns(path: Path) -> dict[str, list]:
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pydict() if path.is_file() else {}


def _floats(values) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in values], float)


def _ranks(a: np.ndarray) -> np.ndarray:
    """Average ranks (ties share their mean rank), shape of ``a``."""
    order = np.argsort(a, kind="stable")
    ranks = np.empty(len(a))
    ranks[order] = np.arange(len(a), dtype=float)
    sa = a[order]
    edges = np.flatnonzero(np.r_[True, sa[1:] != sa[:-1], True])
    for lo, hi in zip(edges[:-1], edges[1:]):
        ranks[order[lo:hi]] = 0.5 * (lo + hi - 1)
    return ranks


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation of the finite pairs; NaN with fewer than 3 or a constant side."""
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3:
        return math.nan
    rx, ry = _ranks(x[keep]), _ranks(y[keep])
    sx, sy = rx.std(), ry.std()
    if sx == 0 or sy == 0:
        return math.nan
    return float(((rx - rx.mean()) * (ry - ry.mean())).mean() / (sx * sy))


def influential(cols: dict[str, list], dimensions: list[str], limit: int = MAX_SCATTERS) -> list[tuple[str, float]]:
    """The sampled dimensions ranked by |Spearman correlation| with the smallest robustness."""
    rob = _floats(cols.get("min_robustness", []))
    scored = []
    for d in dimensions:
        x = _floats(cols.get(d, []))
        if len(x) != len(rob) or np.nanmin(x, initial=math.inf) == np.nanmax(x, initial=-math.inf):
            continue  # a fixed dimension cannot explain anything
        r = spearman(x, rob)
        scored.append((d, r))
    scored.sort(key=lambda t: -abs(t[1]) if math.isfinite(t[1]) else 0.0)
    return scored[:limit]


def _f(v, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{v:.{digits}g}"


def histogram(rob: np.ndarray, uid: str) -> str:
    """Histogram of the smallest robustness; bars at or below 0 (a violated task) in red."""
    finite = rob[np.isfinite(rob)]
    ax = Axes(uid=uid, width=520, height=260, title="Smallest robustness per sample", xlabel="min ρ",
              ylabel="samples")
    if not finite.size:
        return ax.render()
    lo, hi = float(finite.min()), float(finite.max())
    if hi <= lo:
        lo, hi = lo - 0.5 * max(abs(lo), 1e-3), hi + 0.5 * max(abs(hi), 1e-3)
    bins = int(min(40, max(5, math.ceil(math.sqrt(finite.size)))))
    counts, edges = np.histogram(finite, bins=bins, range=(lo, hi))
    for k, c in enumerate(counts):
        if c:
            color = BAD if edges[k + 1] <= 0 else OK if edges[k] > 0 else "#edc948"
            ax.band([edges[k], edges[k + 1]], [0, 0], [c, c], color=color, opacity=0.75)
    ax.hline(0.0, color="#888", width=0.8)
    if lo <= 0 <= hi:
        ax.vline(0.0, color=BAD, text="violation ≤ 0")
    return ax.render()


def scatter(x: np.ndarray, rob: np.ndarray, ok: np.ndarray, name: str, r: float, uid: str) -> str:
    ax = Axes(uid=uid, width=380, height=250, title=f"{name}  (Spearman {r:+.2f})" if math.isfinite(r) else name,
              xlabel=name, ylabel="min ρ")
    keep = np.isfinite(x) & np.isfinite(rob)
    if keep.any() and ok[keep].any():
        ax.markers(x[keep & ok], rob[keep & ok], color=NEUTRAL, size=3.0, label="satisfied")
    if keep.any() and (~ok[keep]).any():
        ax.markers(x[keep & ~ok], rob[keep & ~ok], color=BAD, size=3.5, shape="square", label="violated")
    if keep.any() and rob[keep].min() <= 0:  # the violation threshold, only when a sample reaches it
        ax.hline(0.0, color=BAD, width=0.8, dash="3 3")
    return ax.render()


def progress_curve(curve: list, uid: str) -> str:
    y = _floats(curve)
    ax = Axes(uid=uid, width=520, height=260, title="Falsifier: smallest objective found", xlabel="simulations",
              ylabel="best so far")
    if np.isfinite(y).any():
        ax.line(np.arange(1, len(y) + 1, dtype=float), y, color=palette(1), width=1.8)
        ax.hline(0.0, color=BAD, width=0.8, dash="3 3", label="violation threshold")
    return ax.render()


def _worst_table(summary: dict, dims: list[str]) -> str:
    shown = dims[:MAX_SCATTERS]
    head = "".join(f"<th class=numcol>{escape(d)}</th>" for d in shown)
    rows = []
    for w in summary.get("worst") or []:
        vals = "".join(f"<td class=numcol>{_f((w.get('values') or {}).get(d))}</td>" for d in shown)
        mark = ('<span class="badge ok">satisfied</span>' if w["satisfied"]
                else '<span class="badge bad">violated</span>')
        dom = "inside" if w["inside_domain"] else "outside"
        rows.append(f"<tr><td class=numcol>{w['sample']}</td><td class=numcol>{_f(w['min_robustness'])}</td>"
                    f"<td class=numcol>{w['agent']}</td><td>{mark}</td><td>{dom}</td>{vals}"
                    f"<td class=code>{escape(w['reproduce'])}</td></tr>")
    if not rows:
        rows.append(f'<tr><td class=empty colspan="{6 + len(shown)}">no samples</td></tr>')
    return ('<table class="static" id="table-worst"><thead><tr><th class=numcol>sample</th>'
            "<th class=numcol>min ρ</th><th class=numcol>agent</th><th>verdict</th><th>domain</th>"
            f"{head}<th>reproduce</th></tr></thead><tbody>{''.join(rows)}</tbody></table>")


def _cards(summary: dict) -> str:
    n = summary["samples"]
    rate = summary.get("satisfaction_rate")
    lo, hi = summary.get("confidence_95") or (0.0, 1.0)
    cls = "ok" if n and summary["satisfied"] == n else "bad"
    rate_text = "—" if rate is None else f"{100 * rate:.1f} %"
    inside = summary.get("satisfaction_rate_inside_domain")
    cards = [
        f'<div class="card" id="card-rate"><h3>Satisfaction rate</h3><div class="big {cls}">{rate_text}</div>'
        f"<p>{summary['satisfied']} of {n} samples satisfy every task</p>"
        f"<p class=small>95 % interval [{100 * lo:.1f} %, {100 * hi:.1f} %] "
        f"({escape(summary.get('confidence_method', 'Wilson score interval'))})</p></div>",
        f'<div class="card" id="card-domain"><h3>Guarantee domain</h3><dl class="kv">'
        f"<dt>inside</dt><dd>{summary.get('inside_domain', 0)}</dd>"
        f"<dt>outside</dt><dd>{summary.get('outside_domain', 0)}</dd>"
        f"<dt>rate inside</dt><dd>{'—' if inside is None else f'{100 * inside:.1f} %'}</dd>"
        f"<dt>violations inside</dt><dd>{summary.get('violations_inside_domain', 0)}</dd></dl></div>",
        f'<div class="card" id="card-worst"><h3>Smallest robustness</h3>'
        f'<div class="big {"ok" if (summary.get("min_robustness") or 0) > 0 else "bad"}">'
        f"{_f(summary.get('min_robustness'))}</div><p>seed {summary.get('seed')}, "
        f"{len(summary.get('dimensions') or [])} sampled dimensions</p></div>",
    ]
    fals = summary.get("falsification")
    if fals:
        badge = ('<span class="badge bad">violation found</span>' if fals.get("violation_found")
                 else '<span class="badge ok">no violation found</span>')
        cards.append(f'<div class="card" id="card-falsify"><h3>Falsification (CMA-ES)</h3>'
                     f'<div class="big">{_f(fals.get("best_objective"))}</div>'
                     f"<p>{badge}</p><p class=small>{fals.get('evaluations')} simulations, smallest "
                     f"{escape(str(fals.get('objective')))}; candidate {fals.get('best_sample')}; "
                     f"{escape(str(fals.get('stopped')))}</p></div>")
    return f'<div class="cards">{"".join(cards)}</div>'


def find_plots(found: dict, uid) -> str:
    """``sweep.find``'s points: the satisfaction rate and the smallest robustness against the
    dimension searched, the bracket ``[holds, breaks]`` marked (two inline SVG figures)."""
    pts = sorted(found.get("points") or [], key=lambda p: p["value"])
    x = _floats([p["value"] for p in pts])
    name = str(found.get("dimension", ""))
    rate = Axes(uid=uid(), width=460, height=250, title=f"Satisfaction rate against {name}", xlabel=name,
                ylabel="rate")
    rob = Axes(uid=uid(), width=460, height=250, title=f"Smallest robustness against {name}", xlabel=name,
               ylabel="min ρ")
    if len(pts):
        rate.line(x, _floats([p["satisfaction_rate"] for p in pts]), color=palette(0), width=1.6)
        rate.markers(x, _floats([p["satisfaction_rate"] for p in pts]), color=NEUTRAL, size=3.0)
        y = _floats([p["min_robustness"] for p in pts])
        if np.isfinite(y).any():
            rob.line(x[np.isfinite(y)], y[np.isfinite(y)], color=palette(1), width=1.6)
            rob.markers(x[np.isfinite(y)], y[np.isfinite(y)], color=NEUTRAL, size=3.0)
            rob.hline(0.0, color=BAD, width=0.8, dash="3 3")
        for ax in (rate, rob):
            if found.get("holds") is not None:
                ax.vline(float(found["holds"]), color=OK, text="holds")
            if found.get("breaks") is not None:
                ax.vline(float(found["breaks"]), color=BAD, text="breaks")
    return f'<figure class="plot">{rate.render()}</figure><figure class="plot">{rob.render()}</figure>'


def build_campaign_report(directory: str | Path) -> str:
    """The HTML text of the report of campaign ``directory``."""
    directory = Path(directory)
    summary = json.loads((directory / SUMMARY).read_text(encoding="utf-8"))
    cols = _columns(directory / RUNS)
    dims = list(summary.get("dimensions") or [])
    counter = iter(range(1, 1 << 30))

    def uid() -> str:
        return f"c{next(counter)}"

    rob = _floats(cols.get("min_robustness", []))
    ok = np.array(cols.get("all_satisfied", []), bool)
    ranked = influential(cols, dims)
    scatters = "".join(f'<figure class="plot">{scatter(_floats(cols[d]), rob, ok, d, r, uid())}</figure>'
                       for d, r in ranked)
    more = len([d for d in dims if d in cols]) - len(ranked)
    alarm = (f'<div class="warnings errors"><h3>Alarm</h3><p>{escape(summary["alarm"])}</p></div>'
             if summary.get("alarm") else "")
    fals = summary.get("falsification")
    falsify_section = ""
    if fals:
        falsify_section = (f'<section id="falsify"><h2>Falsification</h2><figure class="plot">'
                           f"{progress_curve(fals.get('curve') or [], uid())}</figure>"
                           "<p class=note>The CMA-ES search starts at the worst Monte-Carlo sample; "
                           "<code>worst.yaml</code> is the scenario of the smallest robustness found, "
                           "<code>stlagc simulate worst.yaml --out DIR</code> reproduces it.</p></section>")
    found = summary.get("find")
    find_section = ""
    if found:
        find_section = (f'<section id="find"><h2>Search: {escape(str(found["dimension"]))}</h2>'
                        f"<p>holds at {_f(found.get('holds'))}, breaks at {_f(found.get('breaks'))} "
                        f"({len(found.get('points') or [])} points tried, each with its samples)</p>"
                        f'<div class="graph-grid wide">{find_plots(found, uid)}</div>'
                        "<p class=note>Bisection assumes the outcome changes once along the range: "
                        "every point tried is plotted, so a second crossing shows.</p></section>")
    name = escape(str(summary.get("scenario", "campaign")))
    nav = ('<a href="#rate">Rate</a><a href="#robustness">Robustness</a><a href="#dimensions">Dimensions</a>'
           '<a href="#worst">Worst samples</a>' + ('<a href="#falsify">Falsification</a>' if fals else "")
           + ('<a href="#find">Search</a>' if found else ""))
    body = (f'<section id="rate"><h2>Satisfaction</h2>{_cards(summary)}{alarm}</section>'
            f'<section id="robustness"><h2>Smallest robustness</h2><figure class="plot">{histogram(rob, uid())}'
            "</figure></section>"
            f'<section id="dimensions"><h2>Robustness against the sampled values</h2>'
            f'<div class="graph-grid wide">{scatters}</div>'
            + (f"<p class=note>{more} further dimension(s) with a weaker rank correlation are not plotted.</p>"
               if more > 0 else "") + "</section>"
            f'<section id="worst"><h2>Worst samples</h2>{_worst_table(summary, dims)}</section>'
            f'{falsify_section}{find_section}')
    return ("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
            f'<meta http-equiv="Content-Security-Policy" content="{CSP}">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            f'<meta name="generator" content="stlagc {escape(__version__)}">'
            f"<title>stlagc campaign — {name}</title><style>{asset('style.css')}</style></head>"
            f'<body><header class="top"><h1>Campaign: {name}</h1><div class="sub">stlagc sweep · '
            f"{summary['samples']} samples · seed {summary.get('seed')}</div>"
            f'<nav class="toc">{nav}</nav></header><main>{body}</main>'
            f"<footer>stlagc {escape(__version__)} · one self-contained file: no scripts, fonts or images "
            "from any other host.</footer>"
            '<script>window.stlagcReport = {ready: true, kind: "campaign"};</script></body></html>\n')


def write_campaign_report(directory: str | Path, output: str | Path) -> CampaignReport:
    """Write the campaign report of ``directory`` to ``output`` (all or nothing)."""
    from .load import write_report

    html = build_campaign_report(directory)
    path = Path(output)
    write_report(path, html)
    summary = json.loads((Path(directory) / SUMMARY).read_text(encoding="utf-8"))
    return CampaignReport(path, len(html.encode()), summary)
