"""The report's "Contracts" section: every cluster's assume-guarantee contracts, and the blame.

Reads only the ``contracts`` sections of ``check.json`` (what each agent assumes and
guarantees, the theorem's compatibility and composition argument) and of ``verdict.json``
(which guarantees broke, when, and the chain of every violated task back to the first
contract broken). Bounded for large teams: the first :data:`CLUSTERS_SHOWN` clusters and
:data:`AGENTS_SHOWN` agents of each, then how many more.
"""

from __future__ import annotations

import math
from collections import defaultdict
from html import escape

from ..wording import plural
from .report_data import ReportData, as_float

CLUSTERS_SHOWN = 12
AGENTS_SHOWN = 8
CHAINS_SHOWN = 20


def _f(v, digits: int = 4) -> str:
    x = as_float(v)
    if math.isnan(x):
        return "\u2014"
    return f"{x:.{digits}g}".replace("-", "\u2212")


def _ids(ids, limit: int = 8) -> str:
    ids = list(ids)
    text = ", ".join(str(i) for i in ids[:limit])
    return text + (f", \u2026 ({len(ids) - limit:,} more)" if len(ids) > limit else "")


def _guarantee(aid: int, g: dict | None) -> str:
    if not g:
        return '<span class="muted">none (task <code>true</code>): guarantees nothing</span>'
    rm, g0, gi, l = (as_float(g.get(k)) for k in ("rho_max", "gamma_0", "gamma_inf", "l"))
    rho = f"\u03c1<sub>{aid}</sub>"
    return (f"{_f(rm - g0)} &lt; {rho} &lt; {_f(rm)} at t = 0, narrowing to {_f(rm - gi)} &lt; {rho} &lt; {_f(rm)}"
            f'<div class="muted small">\u03b3(t) = ({_f(g0)} \u2212 {_f(gi)}) e<sup>\u2212{_f(l)} t</sup> + {_f(gi)}, '
            f"r = {_f(g.get('r'))}</div>")


def _assumption(rec: dict, has_guarantee: dict[int, bool]) -> str:
    nb = rec.get("assumes") or []
    if not nb:
        return '<span class="muted">none (vacuous: no other agent\'s state enters h<sub>i</sub>)</span>'
    vac = [j for j in nb if not has_guarantee.get(j, True)]
    text = f"G<sub>j</sub> of agent{'s' if len(nb) > 1 else ''} {escape(_ids(nb))}"
    if vac:
        text += f' <span class="muted">({escape(_ids(vac))}: no task, vacuous)</span>'
    return text


def _root_phrase(root: dict | None) -> str:
    """A chain's root and its cause, escaped: ``agent 2 (input limit at t = 0.31)``,
    ``agent 1 ← cluster-mate 2's input limit at t = 0.31``, ``agent 3 (UNEXPLAINED)``."""
    if not root:
        return ""
    agent, cause = escape(str(root.get("agent"))), root.get("cause")
    if cause == "unexplained" or not cause:
        return f"agent {agent} (<strong>unexplained</strong>: no failed hypothesis recorded)"
    what = escape(str(root.get("label") or cause))
    when = f" at t = {_f(root.get('cause_at'))}" if root.get("cause_at") is not None else ""
    if cause == "cluster-mate":
        return f"agent {agent} ← cluster-mate {escape(str(root.get('mate')))}&#39;s {what}{when}"
    return f"agent {agent} ({what}{when})"


def _broken_cell(b: dict | None) -> str:
    if b is None:
        return '<span class="badge ok">held</span>'
    root_cause = b.get("root_cause")
    if b.get("cause") == "own":
        cause = "broke its own contract" + (f" ({escape(str(root_cause))})" if root_cause else "")
    else:
        cause = (f"assumption broken first (agent {escape(str(b.get('neighbour')))})"
                 + (f"; root agent {escape(str(b.get('root')))}" if b.get("root") is not None else ""))
    return f'<span class="badge bad">t = {_f(b.get("broken_at"))}</span> <span class="small">{cause}</span>'


def contracts_section(m: ReportData) -> str:
    """The HTML of the Contracts section (a note when ``check.json`` has no contracts)."""
    c = m.check.get("contracts")
    if not c:  # a check.json written before contracts were part of it
        return ('<section id="contracts"><h2>Contracts</h2><p class="note">This <code>check.json</code> has no '
                "contracts section: run <code>stlagc check</code> or <code>stlagc simulate</code> again to see "
                "them.</p></section>")
    vc = (m.verdict or {}).get("contracts") if m.verdict else None
    o = ['<section id="contracts"><h2>Contracts</h2>',
         '<p class="note">Every agent i has the assume-guarantee contract of Sec. <code>subsec:stl_to_agc</code>: '
         'its guarantee G<sub>i</sub> is its funnel, \u03c1<sub>max</sub> \u2212 \u03b3<sub>i</sub>(t) &lt; '
         '\u03c1<sub>i</sub>(x(t)) &lt; \u03c1<sub>max</sub> (eq. <code>goalineq</code>); its assumption '
         'A<sub>i</sub> is that every agent whose state enters h<sub>i</sub> keeps its own guarantee.</p>']
    th = c.get("theorem")
    o.append('<dl class="kv" id="contracts-argument"><dt>theorem</dt><dd>'
             + (f'<code>{escape(str(th))}</code>: {escape(str(c.get("satisfaction")))} satisfaction' if th
                else "none applies")
             + f'</dd><dt>compatibility</dt><dd>{escape(str(c.get("compatibility", "")))}</dd>'
             f'<dt>composition</dt><dd>{escape(str(c.get("composition", "")))}</dd></dl>')
    if vc:
        o.append(_blame_block(vc))
    broken = {int(b["agent"]): b for b in (vc or {}).get("guarantees_broken") or []}
    if c.get("agents") is None and not m.listed:  # above CHECK_AGENTS_LISTED: no per-agent contracts
        o.append(f'<p class="note" id="contracts-unlisted"><code>check.json</code> does not list the contracts '
                 f'of {m.n_agents:,} agents: each agent\'s guarantee is its funnel (the funnel table, '
                 'and every agent in <code>agents.parquet</code>), its assumption the guarantees of the agents '
                 'whose states enter h<sub>i</sub>.</p></section>')
        return "".join(o)
    records = c.get("agents") or []
    has_guarantee = {int(r["id"]): r.get("guarantee") is not None for r in records}
    by_cluster: dict[int, list[dict]] = defaultdict(list)
    for r in records:
        by_cluster[int(r.get("cluster", 0))].append(r)
    deps = c.get("cluster_dependencies") or []
    clusters = sorted(by_cluster)
    for k in clusters[:CLUSTERS_SHOWN]:
        members = by_cluster[k]
        on = deps[k - 1] if 0 < k <= len(deps) else []
        o.append(f'<h3 class="sub" id="contracts-cluster-{k}">Cluster I<sub>{k}</sub> '
                 f'<span class="muted small">{plural(len(members), "agent", grouped=True)}; '
                 + (f"assumes the guarantees of {', '.join(f'I<sub>{j}</sub>' for j in on[:12])}"
                    + (f" and {len(on) - 12:,} more" if len(on) > 12 else "") if on
                    else "assumes nothing of other clusters") + "</span></h3>")
        head = "<th>Agent</th><th>Guarantee G<sub>i</sub></th><th>Assumption A<sub>i</sub></th><th>Starts inside</th>"
        if vc:
            head += "<th>On the run</th>"
        rows = []
        for r in members[:AGENTS_SHOWN]:
            aid = int(r["id"])
            cells = (f"<td>{aid}</td><td>{_guarantee(aid, r.get('guarantee'))}</td>"
                     f"<td>{_assumption(r, has_guarantee)}</td>"
                     f"<td>{'yes' if r.get('starts_inside') else '<strong>no</strong>'}</td>")
            if vc:
                cells += f"<td>{_broken_cell(broken.get(aid))}</td>"
            rows.append(f"<tr>{cells}</tr>")
        o.append(f'<table class="static contracts"><thead><tr>{head}</tr></thead>'
                 f'<tbody>{"".join(rows)}</tbody></table>')
        if len(members) > AGENTS_SHOWN:
            o.append(f'<p class="note">\u2026 {plural(len(members) - AGENTS_SHOWN, "more agent", grouped=True)} '
                     "in this cluster (<code>check.json</code>, <code>contracts.agents</code>, "
                     "lists every contract).</p>")
    if len(clusters) > CLUSTERS_SHOWN:
        o.append(f'<p class="note">\u2026 {plural(len(clusters) - CLUSTERS_SHOWN, "more cluster", grouped=True)}.</p>')
    o.append("</section>")
    return "".join(o)


def _blame_block(vc: dict) -> str:
    n = int(vc.get("broken") or 0)
    if not n:
        return '<p class="note" id="contracts-blame">On the run, every guarantee held at every sample.</p>'
    f = vc.get("first_broken") or {}
    first_root = vc.get("first_root")
    if first_root:  # the first broken is a root (ties put roots first)
        first = f"{_root_phrase(first_root)}, broken at t = {_f(f.get('broken_at'))}"
    else:  # a verdict.json written before roots were named
        first = (f"agent {escape(str(f.get('agent')))} at t = {_f(f.get('broken_at'))} ("
                 + ("it broke its own contract: one of Theorem theorem&#39;s hypotheses (an input limit, a "
                    "disturbance, a model error) failed there" if f.get("cause") == "own"
                    else "its assumption had failed") + ")")
    o = [f'<div class="warnings errors" id="contracts-blame"><h3>Broken contracts ({n:,})</h3>'
         f"<p>The first: {first}.</p>"]
    if vc.get("covered") and vc.get("unexplained_roots"):
        u = (vc.get("unexplained") or [{}])[0]
        count = plural(int(vc["unexplained_roots"]), "unexplained root", grouped=True)
        o.append(f'<p id="contracts-unexplained"><strong>UNEXPLAINED funnel exit of agent '
                 f'{escape(str(u.get("agent")))} at t = {_f(u.get("broken_at"))}</strong> ({count}) in a run '
                 f'Theorem <code>{escape(str(vc.get("theorem")))}</code> covers: this is a counterexample to the '
                 "theorem or a bug in stlagc; please report it with the scenario.</p>")
    items = []
    for v in (vc.get("violations") or [])[:CHAINS_SHOWN]:
        chain = v.get("chain") or []
        if not chain:
            items.append(f"task of agent {escape(str(v.get('agent')))} violated (robustness {_f(v.get('robustness'))}) "
                         "while its guarantee held")
            continue
        steps = " \u2190 ".join(f"agent {escape(str(s.get('agent')))} (t = {_f(s.get('broken_at'))})" for s in chain)
        items.append(f"task of agent {escape(str(v.get('agent')))} violated (robustness {_f(v.get('robustness'))}): "
                     f"{steps}; <strong>blame: "
                     + (_root_phrase(v["root"]) if v.get("root") else
                        f"agent {escape(str((v.get('first_broken') or {}).get('agent')))}") + "</strong>")
    if items:
        o.append("<ul>" + "".join(f"<li>{i}</li>" for i in items) + "</ul>")
    more = int(vc.get("violations_total") or 0) - len(items)
    if more > 0:
        o.append(f'<p class="note">\u2026 {plural(more, "more violated task", grouped=True)} '
                 "(<code>verdict.json</code>, <code>contracts.violations</code>).</p>")
    if vc.get("on_funnel_exit") == "stop":
        o.append('<p class="note">The run stopped at the first funnel exit, so a cascade cannot show: '
                 "simulate with <code>--continue-past-exits</code> (outside the theorem) to see it.</p>")
    o.append("</div>")
    return "".join(o)
