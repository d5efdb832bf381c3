"""Tables: conditions and diagnostics (static HTML), and the column-oriented JSON that
``table.js`` renders for the per-agent verdicts and the funnel parameters.

The JSON is compact on purpose (100,000 agents must stay a few MB): one array per column,
floats with 6 significant digits, booleans as 0/1, non-finite numbers as ``null`` (and
interval bounds as the strings ``"inf"``/``"-inf"``), identical intervals stored once.
"""

from __future__ import annotations

import json
import math
from html import escape

import numpy as np

from .report_data import ReportData, as_float

TABLE_INSTANCES_MAX = 20000  # above this, the agents table lists task rules, the plots each agent's task
STATUS_CLASS = {"ok": "ok", "violated": "bad", "relaxed": "warn", "not-applicable": "na"}
FUNNEL_KEYS = (("t_star", "t*"), ("rho_max", "ρ_max"), ("r", "r"), ("gamma_0", "γ_0"),
               ("gamma_inf", "γ_∞"), ("l", "l"))


def label_kind(label: str | None) -> str:
    """'assmp:task' -> 'Assumption'; the paper's \\label prefixes."""
    if not label:
        return ""
    head = label.split(":")[0].lower()
    if head.startswith(("assmp", "assump")):
        return "Assumption"
    if head.startswith(("thm", "theorem")):
        return "Theorem"
    if head.startswith("remark"):
        return "Remark"
    if head.startswith(("para", "funnelpara", "eq", "goalineq", "controller")):
        return "Eq."
    if head.startswith("sec") or head.startswith("subsec"):
        return "Sec."
    if head.startswith("prop"):
        return "Proposition"
    return ""


def _dict_encoded(n: int, distinct: int) -> bool:
    return n >= 64 and distinct * 3 <= n


def _pack_tokens(tokens: list[str]) -> str:
    """JSON array of the given JSON tokens, dictionary-encoded when few are distinct."""
    index: dict[str, int] = {}
    idx = [index.setdefault(t, len(index)) for t in tokens]
    if _dict_encoded(len(tokens), len(index)):
        return '{"dict":[' + ",".join(index) + '],"idx":[' + ",".join(map(str, idx)) + "]}"
    return "[" + ",".join(tokens) + "]"


def _json_floats(values) -> str:
    a = np.asarray(values, dtype=float)
    if a.size == 0:
        return "[]"
    s = np.char.mod("%.6g", a)
    bad = ~np.isfinite(a)
    if bad.any():
        s = s.astype(object)
        s[bad] = "null"
    return _pack_tokens(s.tolist())


def _json_strs(values: list[str]) -> str:
    index: dict[str, int] = {}
    idx = [index.setdefault(v, len(index)) for v in values]
    dump = lambda xs: json.dumps(xs, ensure_ascii=False, separators=(",", ":"))  # noqa: E731
    if _dict_encoded(len(values), len(index)):
        return '{"dict":' + dump(list(index)) + ',"idx":[' + ",".join(map(str, idx)) + "]}"
    return dump(values)


def _json_ints(values) -> str:
    return "[" + ",".join(str(int(v)) for v in values) + "]"


def _json_bools(values) -> str:
    return "[" + ",".join("null" if v is None else ("1" if v else "0") for v in values) + "]"


def script_json(text: str) -> str:
    """Make JSON text safe inside <script type="application/json">."""
    return text.replace("</", "<\\/").replace("<!--", "\\u003c!--")


def _columns_json(spec_cols: list[dict], data: dict[str, str], extra: dict) -> str:
    head = json.dumps({"columns": spec_cols, **extra}, ensure_ascii=False, separators=(",", ":"))
    body = ",".join(f'{json.dumps(k)}:{v}' for k, v in data.items())
    return head[:-1] + ',"data":{' + body + "}}"


def agents_table_json(m: ReportData) -> str:
    agents = m.agents
    ids = [int(a["id"]) for a in agents]
    cols: list[dict] = [dict(key="id", label="Agent", type="int", link=True)]
    data: dict[str, str] = {"id": _json_ints(ids)}
    cols.append(dict(key="cluster", label="Cluster", type="int"))
    # Clusters are numbered from 1, as the CLI prints I_1, I_2, ... (m.cluster_of is an index).
    data["cluster"] = "[" + ",".join(str(m.cluster_of[i] + 1) if i in m.cluster_of else "null" for i in ids) + "]"
    fams = [str(a.get("family", "")) for a in agents]
    if len(set(fams)) > 1 or (fams and fams[0]):
        cols.append(dict(key="family", label="Family", type="str"))
        data["family"] = _json_strs(fams)
    sort = dict(key="id", dir=1)
    toggles = []
    if m.verdict_by_id:
        vs = [m.verdict_by_id.get(i, {}) for i in ids]
        cols += [dict(key="satisfied", label="Satisfied", type="bool"),
                 dict(key="robustness", label="ρ^φ (robustness)", type="num"),
                 dict(key="funnel_margin", label="Funnel margin", type="num"),
                 dict(key="r", label="r", type="num")]
        data["satisfied"] = _json_bools([v.get("satisfied") if v else None for v in vs])
        data["robustness"] = _json_floats([as_float(v.get("robustness")) for v in vs])
        data["funnel_margin"] = _json_floats([as_float(v.get("funnel_margin")) for v in vs])
        data["r"] = _json_floats([as_float(v.get("r", (m.funnel_by_id.get(i) or {}).get("r")))
                                  for i, v in zip(ids, vs)])
        peaks = [as_float(v.get("peak_input")) for v in vs]  # verdicts before issue 9 have none
        if any(math.isfinite(x) for x in peaks):
            cols.append(dict(key="peak_input", label="Peak |u|", type="num"))
            data["peak_input"] = _json_floats(peaks)
        left = [as_float(v.get("left_funnel_at")) for v in vs]
        if any(math.isfinite(x) for x in left):
            cols.append(dict(key="left", label="Left funnel at", type="num"))
            data["left"] = _json_floats(left)
        sort = dict(key="robustness", dir=1)
        toggles.append(dict(key="satisfied", value=0, label="only violated tasks"))
    cols.append(dict(key="task", label="Task φ_i", type="str", code=True))
    if len(agents) <= TABLE_INSTANCES_MAX:  # each agent's own task: one distinct string per agent
        data["task"] = _json_strs([m.task_text(i) for i in ids])
    else:  # the rule as written, dictionary-encoded: the table of 10^5 agents stays a few MB
        data["task"] = _json_strs([m.rule_text(i) for i in ids])
    cards = sorted(m.focus)
    example = "robustness<0.2  cluster=1" if m.verdict_by_id else "cluster=1  family:room"
    return script_json(_columns_json(cols, data, dict(rows=len(ids), sort=sort, toggles=toggles,
                                                      cards=cards, page=25, example=example)))


def _iv_key(iv) -> tuple:
    if not iv or len(iv) < 2:
        return ()
    if len(iv) == 4 and all(type(v) in (float, int, bool) for v in iv):
        return (float(iv[0]), float(iv[1]), bool(iv[2]), bool(iv[3]))
    lo, hi = as_float(iv[0]), as_float(iv[1])
    lc = bool(iv[2]) if len(iv) > 2 else False
    hc = bool(iv[3]) if len(iv) > 3 else False
    return (lo, hi, lc, hc)


def _iv_json(key: tuple):
    if not key:
        return None

    def b(v):
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return float(f"{v:.6g}")

    return [b(key[0]), b(key[1]), int(key[2]), int(key[3])]


def funnels_table_json(m: ReportData) -> str:
    funnels = list(m.funnel_by_id.values())
    ids = [int(f["id"]) for f in funnels]
    intervals: dict[tuple, int] = {(): -1}
    cols: list[dict] = [dict(key="id", label="Agent", type="int", link=True)]
    data: dict[str, str] = {"id": _json_ints(ids)}
    for key, label in FUNNEL_KEYS:
        cols.append(dict(key=key, label=label, type="interval"))
        data[key] = _json_floats([as_float(f.get(key)) for f in funnels])
        idx = []
        raw_seen: dict[tuple, int] = {}
        for f in funnels:
            raw = (f.get("intervals") or {}).get(key)
            rk = tuple(raw) if isinstance(raw, list | tuple) else ()
            j = raw_seen.get(rk)
            if j is None:
                k = _iv_key(raw)
                j = intervals.get(k)
                if j is None:
                    j = intervals[k] = len(intervals) - 1
                raw_seen[rk] = j
            idx.append(j)
        data[key + "@"] = _pack_tokens([str(j) for j in idx])
    cols += [dict(key="rho0", label="ρ^ψ(x(0))", type="num"), dict(key="rho_opt", label="ρ_opt", type="num"),
             dict(key="relaxed", label="Relaxed", type="bool")]
    data["rho0"] = _json_floats([as_float(f.get("rho0")) for f in funnels])
    data["rho_opt"] = _json_floats([as_float(f.get("rho_opt")) for f in funnels])
    data["relaxed"] = _json_bools([bool(f.get("relaxed")) for f in funnels])
    ivs = [None] * (len(intervals) - 1)
    for k, j in intervals.items():
        if j >= 0:
            ivs[j] = _iv_json(k)
    extra = dict(rows=len(ids), sort=dict(key="id", dir=1), intervals=ivs,
                 toggles=[dict(key="relaxed", value=1, label="only relaxed funnels")],
                 cards=sorted(m.focus), page=10, example="relaxed=1  rho_max>1")
    return script_json(_columns_json(cols, data, extra))


def js_table(tid: str, title: str, payload: str, note: str = "") -> str:
    return (f'<div class="jstable" id="{tid}" data-source="{tid}-data" aria-label="{escape(title)}">'
            f'<noscript><p class="note">This table needs JavaScript (embedded, no network).</p></noscript>'
            f'</div>{note}<script type="application/json" id="{tid}-data">{payload}</script>')


def conditions_table(m: ReportData) -> str:
    conds = m.check.get("conditions") or []
    if not conds:
        return '<p class="note">The check reported no conditions.</p>'
    rows = []
    for c in conds:
        st = str(c.get("status", ""))
        label = str(c.get("label") or "")
        kind = label_kind(label)
        ref = (f'{kind} <code>{escape(label)}</code>' if label else "")
        rows.append(
            f'<tr data-status="{escape(st)}"><td><span class="badge {STATUS_CLASS.get(st, "na")}">'
            f'{escape(st)}</span></td><td>{escape(str(c.get("title", "")))}<div class="muted small">'
            f'{ref} · <code>{escape(str(c.get("code", "")))}</code></div></td>'
            f'<td class="details">{escape(str(c.get("details", "")))}</td></tr>')
    return ('<table class="static" id="conditions-table"><thead><tr><th>Status</th><th>Condition</th>'
            f'<th>Details</th></tr></thead><tbody>{"".join(rows)}</tbody></table>')


DIAG_MAX = 20000
SEV_RANK = {"error": 0, "warning": 1, "note": 2}


def diagnostics_table(m: ReportData) -> str:
    diags = m.check.get("diagnostics") or []
    if not diags:
        return '<p class="note" id="table-diagnostics">No diagnostics.</p>'
    ds = sorted(diags, key=lambda d: SEV_RANK.get(str(d.get("severity")), 3))[:DIAG_MAX]

    def loc(d):
        return f'{d.get("file")}:{d.get("line", "")}:{d.get("column", "")}' if d.get("file") else ""

    cols = [dict(key="severity", label="Severity", type="str", badge=True),
            dict(key="code", label="Code", type="str", code=True, nowrap=True),
            dict(key="message", label="Message", type="str"),
            dict(key="location", label="Location", type="str", code=True, nowrap=True),
            dict(key="hint", label="Hint", type="str")]
    data = {"severity": _json_strs([str(d.get("severity", "")) for d in ds]),
            "code": _json_strs([str(d.get("code", "")) for d in ds]),
            "message": _json_strs([str(d.get("message", "")) for d in ds]),
            "location": _json_strs([loc(d) for d in ds]),
            "hint": _json_strs([str(d.get("hint") or "") for d in ds])}
    payload = script_json(_columns_json(cols, data, dict(rows=len(ds), sort=None, toggles=[], page=10,
                                                             example="warning  code:relax")))
    more = (f'<p class="note">Only the first {DIAG_MAX:,} of {len(diags):,} diagnostics are listed '
            '(all are counted, by code, in the summary).</p>') if len(diags) > DIAG_MAX else ""
    return js_table("table-diagnostics", "diagnostics", payload, more)
