"""Assembly of the one-file HTML report: summary, graphs, tables, plots."""

from __future__ import annotations

import re
from collections import defaultdict
from html import escape
from importlib import resources

import numpy as np

from .. import __version__
from ..wording import plural
from .contracts_view import contracts_section
from .graphs_view import graphs_section
from .numbers import fmt
from .report_data import ReportData
from .plots import agent_card, plane_plot
from .tables import (agents_table_json, conditions_table, diagnostics_table, funnels_table_json,
                     js_table, label_kind)

CSP = ("default-src 'none'; style-src 'unsafe-inline'; script-src 'unsafe-inline'; "
       "img-src data:; font-src 'none'; connect-src 'none'; form-action 'none'; base-uri 'none'")
SECTIONS = (("summary", "Summary"), ("graphs", "Graphs"), ("conditions", "Conditions"),
            ("funnels", "Funnel parameters"), ("contracts", "Contracts"), ("agents", "Agents"), ("plots", "Plots"))
GROUP_LIST_MAX = 2000


def asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def _int(v) -> str:
    try:
        return f"{int(v):,}"
    except (TypeError, ValueError):
        return "\u2014"


def _count(v, noun: str) -> str:
    """``3 agents``, ``1 cluster``; a dash for a missing count."""
    try:
        return plural(int(v), noun, grouped=True)
    except (TypeError, ValueError):
        return f"\u2014 {noun}s"


def _agent_link(m: ReportData, aid) -> str:
    try:
        aid = int(aid)
    except (TypeError, ValueError):
        return "\u2014"
    if aid in m.focus:
        return f'<a href="#agent-{aid}">agent {aid}</a>'
    return f"agent {aid}"


def _ids_text(ids, limit: int = 12) -> str:
    ids = np.sort(np.asarray(ids, dtype=np.int64))
    head = ", ".join(str(i) for i in ids[:limit].tolist())
    return head + (f", … ({len(ids) - limit:,} more)" if len(ids) > limit else "")


def _semantics_text(summary: dict) -> str:
    """One sentence: which semantics decided the verdict (README, "The verdict between the samples")."""
    ref = summary.get("robustness_refinement")
    if not ref:  # a results directory written before the refinement
        return '<p class="muted small" id="verdict-semantics">Robustness on the samples (discrete time).</p>'
    if not ref.get("continuous"):
        why = str((summary.get("verification") or {}).get("semantics", "")).partition("not refined between them: ")[2]
        return ('<p class="muted small" id="verdict-semantics">Robustness on the samples only'
                f'{" (" + escape(why) + ")" if why else ""}.</p>')
    return ('<p class="muted small" id="verdict-semantics">Robustness in continuous time: refined between the samples '
            f'on the integrator\'s interpolant to {fmt(ref.get("tolerance"))} (largest change '
            f'{fmt(ref.get("largest_difference"))}).</p>')


def _satisfaction_text(sat) -> str:
    s = str(sat or "").lower()
    if "strong" in s:
        return ("<strong>uniform strong</strong> satisfaction of every local contract is required "
                "(cyclic cluster interconnection)")
    if "weak" in s:
        return "<strong>weak</strong> satisfaction of the local contracts suffices (acyclic cluster interconnection)"
    return escape(s)


def theorem_card(th: dict, guarantee: dict | None) -> str:
    """The theorem card: which theorem applies to the model (the check) and, for a run, whether
    it covers the run (the verdict's hypotheses ledger, ``guarantee``): only then does the
    card say "covers this run"; otherwise it names the first failed hypotheses and says the
    verdict rests on the STL monitor."""
    label, sat = th.get("label"), th.get("satisfaction")
    if label:
        head = f'{escape(label_kind(label) or "Theorem")} <code>{escape(label)}</code>'
        why = f'<p>{_satisfaction_text(sat)}</p>'
    else:
        head, why = "none applies", "<p>the hypotheses of neither theorem hold</p>"
    if guarantee is None:  # a check without a run: what applies to the model
        cls = "" if label else " bad"
        return f'<div class="card" id="card-theorem"><h3>Theorem</h3><div class="big{cls}">{head}</div>{why}</div>'
    if guarantee.get("covered"):
        return (f'<div class="card" id="card-theorem"><h3>Theorem</h3><div class="big ok">{head}</div>{why}'
                f'<p id="guarantee-statement"><strong>{escape(str(guarantee.get("statement", "")))}</strong></p></div>')
    failed = guarantee.get("failed") or []
    items = "".join(f'<li><code>{escape(str(f.get("code")))}</code> ({escape(str(f.get("paper")))}): '
                    f'{_int(f.get("agents_total"))} agent(s) from t = {fmt(f.get("t_first"))}</li>'
                    for f in failed[:3])
    more = f'<li class="muted">and {len(failed) - 3} more</li>' if len(failed) > 3 else ""
    return (f'<div class="card" id="card-theorem"><h3>Theorem</h3><div class="big bad">no theorem covers this run'
            f'</div><p class="small">{head} applies to the model; failed on the run:</p><ul class="small" '
            f'id="guarantee-failed">{items}{more}</ul><p id="guarantee-statement" class="small">'
            f'{escape(str(guarantee.get("statement", "")))}</p></div>')


def summary_section(m: ReportData) -> str:
    c = m.check
    sc = c.get("scenario") or {}
    s = c.get("summary") or {}
    th = c.get("theorem") or {}
    o = ['<section id="summary"><h2>Summary</h2><div class="cards">']
    o.append(f'<div class="card" id="card-scenario"><h3>Scenario</h3>'
             f'<div class="big">{escape(str(sc.get("name", "?")))}</div>'
             f'<p><code>{escape(str(sc.get("file", "")))}</code></p>'
             f'<p class="muted small">{escape(str(sc.get("description", "")))}</p></div>')
    ok = s.get("ok")
    ok_badge = ('<span class="badge ok">check passed</span>' if ok else
                '<span class="badge bad">check failed</span>' if ok is not None else "")
    o.append(f'<div class="card" id="card-system"><h3>System</h3>'
             f'<div class="big">{_count(s.get("agents", m.n_agents), "agent")}</div>'
             f'<p>{_count(s.get("clusters", m.n_clusters()), "cluster")} · '
             f'{m.edge_count("task"):,} task, {m.edge_count("communication"):,} communication, '
             f'{m.edge_count("coupling"):,} coupling edges</p><p>{ok_badge}</p></div>')
    o.append(theorem_card(th, (m.verdict or {}).get("guarantee")))
    v = (m.verdict or {}).get("summary") if m.verdict else None
    if v:
        allok = bool(v.get("all_satisfied"))
        o.append(f'<div class="card" id="card-verdict"><h3>Verdict</h3>'
                 f'<div class="big {"ok" if allok else "bad"}">'
                 f'{_int(v.get("satisfied"))} / {_int(v.get("total"))}</div>'
                 f'<p>tasks satisfied{"" if allok else " — <strong>not all</strong>"}</p>'
                 f'<dl class="kv"><dt>min robustness</dt><dd>'
                 f'{fmt(v.get("min_robustness"))} ({_agent_link(m, v.get("min_robustness_agent"))})</dd>'
                 f'<dt title="{escape(re.sub("<[^>]+>", "", FUNNEL_MARGIN_TEXT))}">min funnel margin</dt>'
                 f'<dd>{fmt(v.get("min_funnel_margin"))}'
                 + (f' ({_agent_link(m, m.min_margin_agent())})' if m.min_margin_agent() is not None else "")
                 + '</dd>'
                 f'<dt>horizon · samples</dt><dd>{fmt(v.get("horizon"))} · {_int(v.get("samples"))}</dd></dl>'
                 f'{_semantics_text(v)}</div>')
        sv = v.get("solver") or {}
        st = str(sv.get("status", ""))
        good = st.lower() in ("success", "ok", "0", "done", "finished")
        o.append(f'<div class="card" id="card-solver"><h3>Solver</h3>'
                 f'<div class="big">{escape(str(sv.get("method", "?")))} '
                 f'<span class="badge {"ok" if good else "warn"}">{escape(st)}</span></div><dl class="kv">'
                 f'<dt>wall time</dt><dd>{fmt(sv.get("wall_time_s"), 3)} s</dd>'
                 f'<dt>steps</dt><dd>{_int(sv.get("steps"))}</dd>'
                 f'<dt>rhs evaluations</dt><dd>{_int(sv.get("rhs_evaluations"))}</dd>'
                 f'<dt>Jacobian evaluations</dt><dd>{_int(sv.get("jacobian_evaluations"))}</dd></dl>'
                 f'<p class="muted small">{escape(str(sv.get("message", "")))}</p></div>')
    else:
        o.append('<div class="card" id="card-verdict"><h3>Verdict</h3><div class="big">not simulated</div>'
                 '<p class="muted">Report from <code>stlagc check</code> only: run <code>stlagc simulate</code> '
                 'for trajectories and per-agent verdicts.</p></div>')
    o.append("</div>")
    if th.get("text"):
        o.append(f'<div class="theorem" id="theorem-text"><strong>Why:</strong> {escape(str(th["text"]))}</div>')
    o.append(warnings_block(m))
    events = (m.verdict or {}).get("events") or []
    if events:
        o.append(f'<details class="events"><summary>Solver events ({len(events):,})</summary><pre>'
                 f'{escape(chr(10).join(str(e) for e in events[:GROUP_LIST_MAX]))}</pre></details>')
    o.append("</section>")
    return "".join(o)


def _diagnostic_items(m: ReportData, severity: str) -> list[str]:
    """One item per code of the check's diagnostics of ``severity``, with all locations."""
    groups: dict[str, list[dict]] = defaultdict(list)
    for d in m.warning_diagnostics():
        if (str(d.get("severity", "")).lower() == "error") == (severity == "error"):
            groups[str(d.get("code"))].append(d)
    items = []
    cls = "bad" if severity == "error" else "warn"
    for code, ds in sorted(groups.items()):
        first = ds[0]
        loc = f' <code>{escape(str(first.get("file", "")))}:{first.get("line", "")}</code>' if first.get("file") else ""
        text = (f'<span class="badge {cls}">{escape(str(first.get("severity")))}</span> <code>{escape(code)}</code>'
                f'{" × " + format(len(ds), ",") if len(ds) > 1 else ""}: {escape(str(first.get("message", "")))}{loc}')
        if len(ds) > 1:
            lines = [f'{d.get("file", "")}:{d.get("line", "")}:{d.get("column", "")}: {d.get("message", "")}'
                     for d in ds[:GROUP_LIST_MAX]]
            if len(ds) > GROUP_LIST_MAX:
                lines.append(f"... and {len(ds) - GROUP_LIST_MAX:,} more")
            text += (f'<details><summary>all {len(ds):,}</summary><pre>{escape(chr(10).join(lines))}</pre></details>')
        items.append(text)
    return items


def warnings_block(m: ReportData) -> str:
    """Two boxes: errors (red: error diagnostics, violated conditions, tasks not satisfied)
    and warnings (yellow). A run's warning that repeats a check diagnostic is listed once."""
    errors: list[str] = []
    items: list[str] = []
    diag_messages = {str(d.get("message")) for d in m.warning_diagnostics()}
    for w in (m.verdict or {}).get("warnings") or []:
        if str(w) not in diag_messages:  # verdict.json repeats the check's warnings
            items.append(escape(str(w)))
    if m.has_verdict:
        bad = m.violated_ids()
        if len(bad):
            errors.append(f'<strong>{plural(len(bad), "task", grouped=True)} not satisfied</strong>: '
                          f'{"agent" if len(bad) == 1 else "agents"} {escape(_ids_text(bad))}.')
        left = m.left_funnel_ids()
        if len(left):
            items.append(f'{plural(len(left), "agent", grouped=True)} left the prescribed region: '
                         f'{escape(_ids_text(left))}.')
    relaxed = m.relaxed_ids()
    if len(relaxed):
        lab = (m.check.get("theorem") or {}).get("label") or "theorem"
        items.append(f'<strong>{plural(len(relaxed), "relaxed funnel", grouped=True)}</strong> '
                     f'({"agent" if len(relaxed) == 1 else "agents"} {escape(_ids_text(relaxed))}): parameters '
                     f'outside the intervals of eqs. '
                     f'<code>funnelpara1</code>–<code>funnelpara2</code>, so outside the hypotheses of '
                     f'<code>{escape(lab)}</code>; satisfaction rests on the simulation and the STL monitor. '
                     f'<a href="#funnels">Funnel table</a>.')
    for cnd in m.check.get("conditions") or []:
        st = cnd.get("status")
        if st in ("violated", "relaxed"):
            text = (f'<span class="badge {"bad" if st == "violated" else "warn"}">{escape(st)}</span> '
                    f'{escape(str(cnd.get("title", "")))}: {escape(str(cnd.get("details", "")))}')
            (errors if st == "violated" else items).append(text)
    errors += _diagnostic_items(m, "error")
    items += _diagnostic_items(m, "warning")
    o = []
    if errors:
        lis = "".join(f"<li>{i}</li>" for i in errors)
        o.append(f'<div class="warnings errors" id="errors"><h3>Errors ({len(errors)})</h3><ul>{lis}</ul></div>')
    if items:
        lis = "".join(f"<li>{i}</li>" for i in items)
        o.append(f'<div class="warnings" id="warnings"><h3>Warnings ({len(items)})</h3><ul>{lis}</ul></div>')
    elif not errors:
        o.append('<div class="warnings none" id="warnings"><h3>Warnings</h3><p>None.</p></div>')
    return "".join(o)


def tables_sections(m: ReportData) -> str:
    o = ['<section id="conditions"><h2>Assumptions and conditions</h2>',
         conditions_table(m), '<h3 class="sub">Diagnostics</h3>', diagnostics_table(m), "</section>"]
    o.append('<section id="funnels"><h2>Funnel parameters</h2><p class="note">Each value with its interval '
             'from eqs. <code>funnelpara1</code>–<code>funnelpara2</code> (Remark <code>remark:funneldesign</code>); '
             'a highlighted cell lies outside its interval (a relaxed funnel). '
             '\u03b3(t) = (\u03b3<sub>0</sub> \u2212 \u03b3<sub>\u221e</sub>) e<sup>\u2212l t</sup> '
             '+ \u03b3<sub>\u221e</sub>.</p>')
    rows = m.table_rows()
    if m.has_funnels:
        o.append(_rows_note(m, rows, "table-funnels"))
        o.append(js_table("table-funnels", "funnel parameters", funnels_table_json(m, rows)))
    else:
        o.append('<p class="note" id="table-funnels">No funnel parameters (synthesis did not run).</p>')
    o.append("</section>")
    o.append(contracts_section(m))
    o.append('<section id="agents"><h2>Agents</h2>')
    if m.has_verdict:
        o.append('<p class="note">Per-agent verdicts, worst robustness first. Robustness \u03c1<sup>\u03c6</sup> is '
                 'the exact STL robustness of the task on the simulated trajectory; the funnel margin is '
                 f'{FUNNEL_MARGIN_TEXT}. Click a header to sort; an agent id opens its plots.</p>')
    else:
        o.append('<p class="note">No verdict: agents of the scenario, their clusters and tasks.</p>')
    if len(m.focus) < m.n_agents:
        o.append(f'<p class="note">Plotted: {len(m.focus):,} of {m.n_agents:,} agents (their ids are links; '
                 f'the others link to <a href="#plot-other">how to plot them</a>). {HOW_TO_PLOT}</p>')
    o.append(_rows_note(m, rows, "table-agents"))
    o.append(js_table("table-agents", "agents", agents_table_json(m, rows)))
    o.append("</section>")
    return "".join(o)


def _rows_note(m: ReportData, rows: np.ndarray, table: str) -> str:
    """Above :data:`TABLE_ROWS_MAX` agents, which agents a table lists (none below)."""
    if len(rows) >= m.n_agents:
        return ""
    shown = len(rows) if table == "table-agents" else int(m.cols.active[rows].sum())
    total = m.n_agents if table == "table-agents" else int(m.cols.active.sum())
    which = ("the violated tasks first, then the plotted agents and those of smallest robustness and of "
             "smallest funnel margin" if m.has_verdict else "the plotted agents and the first agents")
    where = ("every agent is in <code>agents.parquet</code>" if not m.listed
             else "every agent is in <code>check.json</code>")
    noun = "agents" if table == "table-agents" else "funnels"
    return (f'<p class="note capped" id="{table}-capped">This table lists {shown:,} of {total:,} {noun} '
            f'({which}); {where}.</p>')


FUNNEL_MARGIN_TEXT = ("min over the run of min(\u03c1<sup>\u03c8</sup> \u2212 lower, upper \u2212 "
                      "\u03c1<sup>\u03c8</sup>), in robustness units (not divided by \u03b3): the smallest distance "
                      "of the smooth robustness \u03c1<sup>\u03c8</sup> to the bounds \u03c1<sub>max</sub> "
                      "\u2212 \u03b3(t) and \u03c1<sub>max</sub> of its prescribed region")
HOW_TO_PLOT = ("To plot any other agent, add it to the focus: <code>stlagc report SOURCE --focus ID</code> "
               "(repeatable; SOURCE is the scenario or the results directory), or list it in the scenario "
               "under <code>report: {focus: [ID, ...]}</code>.")


def plots_section(m: ReportData, uid) -> str:
    o = ['<section id="plots"><h2>Plots</h2>']
    groups: dict[str, list[int]] = defaultdict(list)
    for i in m.focus:
        groups[m.why.get(i, "focus")].append(i)
    names = {"focus": "the requested focus agents", "smallest robustness": "the agents with the smallest robustness",
             "smallest funnel margin": "the agents with the smallest funnel margin",
             "first agents": "the first agents", "every agent": "every other agent"}
    why = [f"{names.get(k, k)}: {', '.join(str(i) for i in ids)}" for k, ids in groups.items()]
    every = len(m.focus) >= m.n_agents
    o.append(f'<p class="note" id="plot-other">Shown: {"; ".join(why)}'
             + (" (every agent of the scenario)." if every else f' ({len(m.focus):,} of {m.n_agents:,} agents). '
                                                                + HOW_TO_PLOT)
             + '</p><p class="note">In the prescribed-region plots the dashed lines are '
             '\u03c1<sub>max</sub> and \u03c1<sub>max</sub> \u2212 \u03b3(t), the dotted line is the level r, '
             'and the solid line is \u03c1<sup>\u03c8</sup>(x(t)).'
             + ("" if m.has_traj else " No trajectory: only the funnel bounds, from the parameters.") + "</p>")
    plane = plane_plot(m, uid())
    if plane:
        o.append(f'<figure class="plot plane" data-plot="plane">{plane}<figcaption>Trajectories on the position plane '
                 '(hollow circle: start, filled: end; triangles: orientation). Solid lines: communication links, '
                 'dotted: dynamical couplings, drawn between the start (faint) and the end positions. '
                 'The slider moves each agent\'s marker (and heading line) to its position at the time shown.'
                 '</figcaption></figure>')
    cards = "".join(agent_card(m, aid, uid) for aid in m.focus)
    o.append(cards if m.has_traj else f'<div class="card-grid">{cards}</div>')
    o.append("</section>")
    return "".join(o)


def assemble(m: ReportData) -> str:
    counter = iter(range(1, 1 << 30))

    def uid() -> str:
        return f"s{next(counter)}"

    sc = m.check.get("scenario") or {}
    name = str(sc.get("name", "scenario"))
    nav = "".join(f'<a href="#{k}">{t}</a>' for k, t in SECTIONS)
    body = [summary_section(m), graphs_section(m, uid), tables_sections(m), plots_section(m, uid)]
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f'<meta http-equiv="Content-Security-Policy" content="{CSP}">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<meta name="generator" content="stlagc {escape(__version__)}">'
        f"<title>stlagc report — {escape(name)}</title><style>{asset('style.css')}</style></head>"
        f'<body><header class="top"><h1>{escape(name)}</h1><div class="sub">stlagc report · '
        f'<code>{escape(str(sc.get("file", "")))}</code> · {plural(m.n_agents, "agent", grouped=True)}</div>'
        f'<nav class="toc">{nav}</nav></header><main>{"".join(body)}</main>'
        f'<footer>stlagc {escape(__version__)} · one self-contained file: no scripts, fonts or images '
        'from any other host.</footer>'
        f"<script>{asset('table.js')}</script></body></html>\n"
    )
