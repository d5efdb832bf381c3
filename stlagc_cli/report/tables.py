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

from ..json_numbers import NonFinite, json_number
from ..outputs.columns import CHECK_COLUMNS, FUNNEL_PARAMETERS, names, pick
from .agents import FUNNEL_MARGIN, ID, PEAK_INPUT, R, ROBUSTNESS, SATISFIED
from .report_data import ReportData

# The tables' keys that are columns of agents.parquet take their names from outputs/columns.py
# (``pick`` refuses a name nobody writes); ``left`` is the page's own short key.
CLUSTER, FAMILY, TASK, RHO0, RHO_OPT, RELAXED, MAX_PERIOD = names(
    pick(CHECK_COLUMNS, "cluster", "family", "task", "rho0", "rho_opt", "relaxed", "max_period"))

TABLE_INSTANCES_MAX = 20000  # above this, the agents table lists task rules, the plots each agent's task
STATUS_CLASS = {"ok": "ok", "violated": "bad", "relaxed": "warn", "not-applicable": "na"}
# The funnel parameters' columns (outputs/columns.FUNNEL_PARAMETERS, in order) and their labels.
FUNNEL_KEYS = tuple(zip(FUNNEL_PARAMETERS, ("t*", "ρ_max", "r", "γ_0", "γ_∞", "l"), strict=True))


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


def script_json(text: str) -> str:
    """Make JSON text safe inside <script type="application/json">."""
    return text.replace("</", "<\\/").replace("<!--", "\\u003c!--")


def _columns_json(spec_cols: list[dict], data: dict[str, str], extra: dict) -> str:
    head = json.dumps({"columns": spec_cols, **extra}, ensure_ascii=False, separators=(",", ":"))
    body = ",".join(f'{json.dumps(k)}:{v}' for k, v in data.items())
    return head[:-1] + ',"data":{' + body + "}}"


def _json_bool_codes(codes: np.ndarray) -> str:
    """JSON of int8 codes 1 / 0 / UNSET (-1) as 1, 0, null."""
    return "[" + ",".join(np.array(["null", "0", "1"])[np.asarray(codes, np.int64) + 1].tolist()) + "]"


def agents_table_json(m: ReportData, rows: np.ndarray) -> str:
    """The agents table of the agents at ``rows`` (:meth:`ReportData.table_rows`)."""
    c = m.cols
    ids = c.ids[rows]
    cols: list[dict] = [dict(key=ID, label="Agent", type="int", link=True)]
    data: dict[str, str] = {ID: _json_ints(ids.tolist())}
    cols.append(dict(key=CLUSTER, label="Cluster", type="int"))
    # Clusters are numbered from 1, as the CLI prints I_1, I_2, ... (the column holds an index).
    data[CLUSTER] = "[" + ",".join(str(k + 1) if k >= 0 else "null" for k in c.cluster[rows].tolist()) + "]"
    fams = c.family.take(rows)
    if len(set(fams)) > 1 or (fams and fams[0]):
        cols.append(dict(key=FAMILY, label="Family", type="str"))
        data[FAMILY] = _json_strs(fams)
    sort = dict(key=ID, dir=1)
    toggles = []
    if m.has_verdict:
        cols += [dict(key=SATISFIED, label="Satisfied", type="bool"),
                 dict(key=ROBUSTNESS, label="ρ^φ (robustness)", type="num"),
                 dict(key=FUNNEL_MARGIN, label="Funnel margin", type="num"),
                 dict(key=R, label="r", type="num")]
        data[SATISFIED] = _json_bool_codes(c.satisfied[rows])
        data[ROBUSTNESS] = _json_floats(c.robustness[rows])
        data[FUNNEL_MARGIN] = _json_floats(c.funnel_margin[rows])
        data[R] = _json_floats(np.where(c.in_verdict[rows], c.verdict_r[rows], np.nan))
        peaks = c.peak_input[rows]  # verdicts before issue 9 have none
        if np.isfinite(peaks).any():
            cols.append(dict(key=PEAK_INPUT, label="Peak |u|", type="num"))
            data[PEAK_INPUT] = _json_floats(peaks)
        left = c.left_funnel_at[rows]
        if np.isfinite(left).any():
            cols.append(dict(key="left", label="Left funnel at", type="num"))
            data["left"] = _json_floats(left)
        sort = dict(key=ROBUSTNESS, dir=1)
        toggles.append(dict(key=SATISFIED, value=0, label="only violated tasks"))
    cols.append(dict(key=TASK, label="Task φ_i", type="str", code=True))
    if m.n_agents <= TABLE_INSTANCES_MAX and c.task_instance is not None:  # each agent's own task
        data[TASK] = _json_strs(c.task_instance.take(rows))
    else:  # the rule as written, dictionary-encoded: the table of 10^5 agents stays a few MB
        data[TASK] = _json_strs(c.task.take(rows))
    cards = sorted(m.focus)
    example = "robustness<0.2  cluster=1" if m.has_verdict else "cluster=1  family:room"
    return script_json(_columns_json(cols, data, dict(rows=len(ids), sort=sort, toggles=toggles,
                                                      cards=cards, page=25, example=example)))


def _iv_json(key: tuple):
    if not key:
        return None

    def b(v):  # 6 significant digits; a non-finite end by the JSON rule of check.json (NonFinite.STRING)
        return float(f"{v:.6g}") if math.isfinite(v) else json_number(v, NonFinite.STRING)

    return [b(key[0]), b(key[1]), int(key[2]), int(key[3])]


def _interval_numbers(m: ReportData, rows: np.ndarray) -> tuple[dict[str, np.ndarray], list]:
    """Each parameter's interval as an index into one list of distinct intervals (-1: none),
    numbered by first appearance (parameter by parameter, then row by row), and that list."""
    keys, first_vals = [], []
    for key, _label in FUNNEL_KEYS:
        iv = m.cols.intervals[key]
        lo, hi = iv.lo[rows], iv.hi[rows]
        canon = lambda a: np.where(np.isnan(a), np.nan, a + 0.0).view(np.int64)  # noqa: E731  -0 is 0, one NaN
        keys.append(np.column_stack([canon(lo), canon(hi), iv.lo_closed[rows], iv.hi_closed[rows],
                                     ~iv.present[rows]]).astype(np.int64))
        first_vals.append(np.column_stack([lo, hi, iv.lo_closed[rows], iv.hi_closed[rows]]))
    allk, allv = np.concatenate(keys), np.concatenate(first_vals)
    present = allk[:, 4] == 0
    number = np.full(len(allk), -1, np.int64)
    ivs: list = []
    if present.any():
        uniq, first, inverse = np.unique(allk[present], axis=0, return_index=True, return_inverse=True)
        rank = np.empty(len(uniq), np.int64)
        rank[np.argsort(first, kind="stable")] = np.arange(len(uniq))
        number[present] = rank[inverse.ravel()]
        vals = allv[present][np.sort(first)]
        ivs = [_iv_json((float(a), float(b), bool(c), bool(d))) for a, b, c, d in vals.tolist()]
    split = np.split(number, len(FUNNEL_KEYS))
    return {key: part for (key, _label), part in zip(FUNNEL_KEYS, split)}, ivs


def funnels_table_json(m: ReportData, rows: np.ndarray) -> str:
    """The funnel table of the agents at ``rows`` that have a funnel."""
    c = m.cols
    rows = rows[c.active[rows]]
    ids = c.ids[rows]
    numbers, ivs = _interval_numbers(m, rows)
    cols: list[dict] = [dict(key=ID, label="Agent", type="int", link=True)]
    data: dict[str, str] = {ID: _json_ints(ids.tolist())}
    for key, label in FUNNEL_KEYS:
        cols.append(dict(key=key, label=label, type="interval"))
        data[key] = _json_floats(c.params[key][rows])
        data[key + "@"] = _pack_tokens([str(j) for j in numbers[key].tolist()])
    cols += [dict(key=RHO0, label="ρ^ψ(x(0))", type="num"), dict(key=RHO_OPT, label="ρ_opt", type="num"),
             dict(key=RELAXED, label="Relaxed", type="bool")]
    data[RHO0] = _json_floats(c.rho0[rows])
    data[RHO_OPT] = _json_floats(c.rho_opt[rows])
    data[RELAXED] = _json_bool_codes(c.relaxed[rows].astype(np.int8))
    if c.max_period is not None:  # a scenario with a control period: the slowest period each funnel tolerates
        cols.append(dict(key=MAX_PERIOD, label="slowest period (s)", type="num"))
        data[MAX_PERIOD] = _json_floats(c.max_period[rows])
    extra = dict(rows=len(ids), sort=dict(key=ID, dir=1), intervals=ivs,
                 toggles=[dict(key=RELAXED, value=1, label="only relaxed funnels")],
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

    cols: list[dict] = [dict(key="severity", label="Severity", type="str", badge=True),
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
