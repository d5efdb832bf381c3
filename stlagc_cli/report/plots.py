"""The paper's plots for chosen agents: prescribed region with the robustness inside
(Figs. funnel_example, room, robot), state and input trajectories (Fig. room_temperature),
and robots on the plane (Fig. robot_position)."""

from __future__ import annotations

import json
import math
import re
from html import escape

import numpy as np

from ..json_numbers import NonFinite, json_number
from .numbers import fmt
from .report_data import ReportData, as_float, gamma
from .svg import INK, Axes, palette

RHO = "#1f5fa8"       # robustness curve
BOUND = "#333333"     # funnel bounds (dashed)
LEVEL = "#c0392b"     # level r (dotted)
REGION = "#9ec3ea"    # prescribed region fill
TARGET = "#59a14f"    # target regions
BAD = "#d62728"

_NUM = r"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?"
# |X - c| <= d   or   abs(X - c) <= d     (X a state component name, c and d numbers)
_ABS = re.compile(rf"(?:abs\(|\|)\s*([A-Za-z_][\w.]*(?:\[\s*\w+\s*\])?)\s*-\s*"
                  rf"\(?({_NUM})\)?\s*(?:\)|\|)\s*<=?\s*({_NUM})")
# norm(X - [a, b]) <= d   or   ||X - [a; b]|| <= d
_NORM = re.compile(rf"(?:norm\(|\|\|)\s*([A-Za-z_][\w.]*(?:\[\s*\w+\s*\])?)\s*-\s*"
                   rf"\[\s*({_NUM})\s*[,;]\s*({_NUM})\s*\]\s*(?:\)|\|\|)\s*<=?\s*({_NUM})")


_ENTRY = re.compile(r"(.+)\[(\d+)\]")


def component_label(name: str, agent: int | str) -> str:
    """A state column's label in the task syntax, so it never reads as an agent reference:
    entry 0 of ``p`` (named ``p[0]`` in check.json) of agent 3 is ``p[3][0]``, a scalar ``T``
    is ``T[3]``; ``agent`` may be ``"i"`` for a plot of several agents."""
    entry = _ENTRY.fullmatch(name)
    return f"{entry.group(1)}[{agent}][{entry.group(2)}]" if entry else f"{name}[{agent}]"


def _base(name: str) -> str:
    return re.sub(r"\[.*$", "", name).split(".")[-1]


def scalar_targets(task: str, comps: list[str]) -> list[tuple[float, float]]:
    """Constant target bands ``|comp - c| <= d`` read off the task (best effort)."""
    out = []
    bases = {_base(c) for c in comps}
    for m in _ABS.finditer(task or ""):
        if _base(m.group(1)) in bases or len(comps) == 1:
            c, d = float(m.group(2)), float(m.group(3))
            out.append((c - d, c + d))
    return out


def planar_goals(task: str) -> list[tuple[float, float, float]]:
    return [(float(a), float(b), float(d)) for _n, a, b, d in _NORM.findall(task or "")]


def funnel_plot(m: ReportData, aid: int, uid: str) -> str:
    f = m.funnel_of(aid)
    ax = Axes(uid=uid, title=f"Prescribed region, agent {aid}", xlabel="t",
              ylabel="\u03c1^{\u03c8}", legend_rows=1)
    rho = m.series("rho_psi", aid)
    if m.has_traj:
        t = m.t()
    else:
        t = np.linspace(0.0, m.horizon(), 300)
    if f is None and rho is None:
        return ""
    lower = m.series("funnel_lower", aid)
    upper = m.series("funnel_upper", aid)
    if f is not None:
        rmax = as_float(f.get("rho_max"))
        if lower is None:
            lower = rmax - gamma(f, t)
        if upper is None:
            upper = np.full_like(t, rmax)
    if lower is not None and upper is not None:
        ax.band(t, lower, upper, color=REGION, opacity=0.25)
        ax.line(t, upper, color=BOUND, width=1.2, dash="6 4", label="\u03c1_{max}, \u03c1_{max} \u2212 \u03b3(t)")
        ax.line(t, lower, color=BOUND, width=1.2, dash="6 4")
    if f is not None:
        r = as_float(f.get("r"))
        if math.isfinite(r):
            ax.hline(r, color=LEVEL, width=1.2, dash="1.5 2.5", label=f"r = {r:.3g}")
        ts = as_float(f.get("t_star"))
        if math.isfinite(ts):
            ax.vline(ts, color="#555", dash="3 3", text="t*")
    if rho is not None:
        ax.line(t, rho, color=RHO, width=1.9, label="\u03c1^{\u03c8}(x(t))")
    v = m.verdict_of(aid) or {}
    left = v.get("left_funnel_at")
    if left is not None and math.isfinite(as_float(left)):
        ax.vline(as_float(left), color=BAD, dash=None, width=1.4, text="left its funnel", text_at="top")
    return ax.render()


def state_plot(m: ReportData, aid: int, uid: str) -> str:
    if m.traj is None or not m.has_traj or "x" not in m.traj or m.not_saved(aid):
        return ""  # the last: a store that kept other agents only (--save)
    cols = m.state_columns(aid)
    if not cols:
        return ""
    t = m.t()
    names = [n for n, _c in cols]
    ax = Axes(uid=uid, title=f"State x_{{{aid}}}", xlabel="t",
              ylabel=component_label(names[0], aid) if len(names) == 1 else "state", legend_rows=1)
    task = m.task_text(aid)
    for k, (lo, hi) in enumerate(scalar_targets(task, names)):
        ax.hspan(lo, hi, color=TARGET, opacity=0.16, label="target region" if k == 0 else None)
    xs = m.x_cols([c for _n, c in cols])
    for k, name in enumerate(names):
        ax.line(t, xs[:, k], color=palette(k), width=1.6, label=component_label(name, aid))
    return ax.render()


def input_plot(m: ReportData, aid: int, uid: str) -> str:
    got = m.u_cols(aid)
    if got is None:
        return ""
    cols, u = got
    t = m.t()
    clock = sampled_control(m)
    title = f"Input u_{{{aid}}}" + (f" (held: {clock})" if clock else "")
    ax = Axes(uid=uid, title=title, xlabel="t", ylabel="u", legend_rows=1)
    for k in range(u.shape[1]):
        if clock and len(t) > 1:  # a held input: a step at every sample, as the plant received it
            ax.line(np.repeat(t, 2)[1:], np.repeat(u[:, k], 2)[:-1], color=palette(k + 3), width=1.5,
                    label=f"u[{aid}][{k}]" if u.shape[1] > 1 else None)
            continue
        ax.line(t, u[:, k], color=palette(k + 3), width=1.5,
                label=f"u[{aid}][{k}]" if u.shape[1] > 1 else None)
    if len(t):  # the peak of |u_i| (verdict's peak_input): where the demand is largest
        norms = np.sqrt(np.sum(u * u, axis=1))
        if np.isfinite(norms).any():
            k = int(np.nanargmax(norms))
            comp = int(np.argmax(np.abs(u[k])))
            ax.markers([t[k]], [u[k, comp]], color=palette(comp + 3), shape="circle", size=5.0,
                       label=f"peak |u| = {norms[k]:.4g}")
    return ax.render()


def sampled_control(m: ReportData) -> str:
    """``"period 0.05 s, delay 0.01 s"`` for a sampled-data run (the verdict's
    ``summary.solver.control``), "" for the continuous loop."""
    control = ((m.verdict or {}).get("summary") or {}).get("solver", {}).get("control") or {}
    if not control.get("sampled_agents"):
        return ""
    words = "period " + ", ".join(f"{p:g}" for p in control.get("period", [])) + " s"
    if any(d > 0 for d in control.get("delay", [])):
        words += ", delay " + ", ".join(f"{d:g}" for d in control.get("delay", [])) + " s"
    net = control.get("network")
    if net:
        words += f", network delay {net['delay']:g} s, loss {net['loss']:g}"
    return words


def agent_card(m: ReportData, aid: int, uid) -> str:
    v = m.verdict_of(aid)
    f = m.funnel_of(aid) or {}
    cluster = m.cluster(aid)
    bits = [f'cluster I<sub>{cluster + 1}</sub>' if cluster is not None else "cluster ?",
            escape(m.family(aid))]
    badge = ""
    if v is not None:
        ok = bool(v.get("satisfied"))
        unverified = v.get("robustness") is None  # the task's window reaches past the end of the run
        badge = (f'<span class="badge {"ok" if ok else "warn" if unverified else "bad"}">'
                 f'{"satisfied" if ok else "not verified" if unverified else "violated"}</span>')
        bits.append("\u03c1<sup>\u03c6</sup> not verified (the run ended before the task's window)" if unverified
                    else f'\u03c1<sup>\u03c6</sup> = {fmt(v.get("robustness"), 4, plain=True)}')
        bits.append(f'funnel margin {fmt(v.get("funnel_margin"), 3, plain=True)}')
    if f.get("relaxed"):
        bits.append('<span class="badge warn">relaxed funnel</span>')
    why = f'<span class="tag">{escape(m.why[aid])}</span>' if aid in m.why else ""
    plots = [funnel_plot(m, aid, uid()), state_plot(m, aid, uid()), input_plot(m, aid, uid())]
    kinds = ["funnel", "state", "input"]
    figs = "".join(f'<figure class="plot" data-plot="{k}" data-agent="{aid}">{p}</figure>'
                   for k, p in zip(kinds, plots) if p)
    return (f'<article class="agent-card" id="agent-{aid}"><header><h3>Agent {aid} {badge} {why}</h3>'
            f'<p class="meta">{" · ".join(b for b in bits if b)}</p>'
            f'<code class="task">{escape(m.task_text(aid))}</code>'
            + (f'<p class="rule muted small">rule as written: <code>{escape(m.rule_text(aid))}</code></p>'
               if m.rule_text(aid) and m.rule_text(aid) != m.task_text(aid) else "")
            + (f'<p class="note muted small">Not in <code>trajectory.zarr</code> (<code>--save</code> kept other '
               f'agents): its funnel from the parameters only. Keep it with <code>stlagc simulate ... '
               f'--save all@auto+{aid}</code>.</p>' if m.not_saved(aid) else "")
            + '</header>'
            f'<div class="plot-row">{figs}</div></article>')


# ---------------------------------------------------------------- the plane
PLANE_MAX = 30


def plane_agents(m: ReportData) -> list[int]:
    planar = m.planar_ids()
    if len(planar) <= PLANE_MAX:
        return planar.tolist()
    chosen = [i for i in m.focus if i in planar]
    pset = set(planar.tolist()) if m.graphs_listed else set()  # no edge lists: no neighbours to add
    for k in ("communication", "task", "coupling"):
        e = m.edges[k]
        for f in list(chosen):
            for j in np.concatenate([e[e[:, 0] == f, 1], e[e[:, 1] == f, 0]]).tolist() if len(e) else []:
                if j in pset and j not in chosen and len(chosen) < PLANE_MAX:
                    chosen.append(int(j))
    return sorted(chosen)


def _position(m: ReportData, aid: int) -> tuple[int, int]:
    """The position columns of a planar agent (``plane_agents`` lists planar agents only)."""
    cols = m.position_columns(aid)
    if cols is None:
        raise ValueError(f"agent {aid} is not planar")
    return cols


def plane_plot(m: ReportData, uid: str) -> str:
    if m.traj is None or not m.has_traj or "x" not in m.traj:
        return ""
    ids = plane_agents(m)
    if not ids:
        return ""
    t = m.t()
    position = {i: _position(m, i) for i in ids}  # plane_agents chose planar agents only
    names = {n for i in ids for n, c in m.state_columns(i) if c in position[i]}
    # one position component across the agents: 'q[i][0]', as a task would write it
    xlabel, ylabel = [component_label(n, "i") for n in sorted(names)] if len(names) == 2 else ["x", "y"]
    ax = Axes(uid=uid, width=760, height=520, equal=True, xlabel=xlabel, ylabel=ylabel,
              title="Robots on the plane" + ("" if len(ids) == m.planar_count() else
                                             f" ({len(ids)} agents near the focus)"))
    start, end = {}, {}
    for aid in ids:
        cx, cy = position[aid]
        xy = m.x_cols([cx, cy])
        ok = np.isfinite(xy).all(axis=1)
        if not ok.any():
            continue
        first, last = int(np.argmax(ok)), len(ok) - 1 - int(np.argmax(ok[::-1]))
        start[aid], end[aid] = xy[first], xy[last]
    sset = set(start)
    for kind, color, width, dash in (("communication", "#555", 1.1, None), ("coupling", "#a23b3b", 1.3, "2 3")):
        e = m.edges[kind]
        pairs = sorted({(min(a, b), max(a, b)) for a, b in e.tolist() if a in sset and b in sset and a != b})
        if not pairs:
            continue
        lab = "communication link" if kind == "communication" else "dynamical coupling"
        ax.segments([(*start[a], *start[b]) for a, b in pairs], opacity=0.35, color=color, width=width, dash=dash)
        ax.segments([(*end[a], *end[b]) for a, b in pairs], label=lab + " (start, end)", color=color, width=width,
                    dash=dash)
    goals_done = set()
    for aid in ids:
        for gx, gy, r in planar_goals(m.task_text(aid)):
            if (gx, gy, r) in goals_done:
                continue
            goals_done.add((gx, gy, r))
            ax.circle(gx, gy, r, color=TARGET, label="goal region" if len(goals_done) == 1 else None)
    for k, aid in enumerate(ids):
        if aid not in start:
            continue
        col = palette(k)
        cx, cy = position[aid]
        xy = m.x_cols([cx, cy])
        ax.line(xy[:, 0], xy[:, 1], color=col, width=1.6, label=f"agent {aid}")
        ax.markers([start[aid][0]], [start[aid][1]], color=col, size=4.2, filled=False)
        ax.labels([start[aid][0]], [start[aid][1]], [str(aid)], color=col)
        ax.markers([end[aid][0]], [end[aid][1]], color=col, size=4.6)
        hc = m.heading_column(aid)
        if hc is not None:
            th = m.x_cols([hc])[:, 0]
            idx = np.unique(np.linspace(0, len(t) - 1, 7).astype(int))
            ok = np.isfinite(xy[idx]).all(axis=1) & np.isfinite(th[idx])
            idx = idx[ok]
            ax.markers(xy[idx, 0], xy[idx, 1], color=col, shape="triangle", size=4.5,
                       angle=th[idx], filled=True)
    ax.markers([], [], color=INK, filled=False, label="start")
    ax.markers([], [], color=INK, label="end")
    if any(m.heading_column(i) is not None for i in ids):
        ax.markers([], [], color=INK, shape="triangle", label="orientation")
    now = [aid for aid in ids if aid in start]
    overlay, payload = _time_slider_overlay(m, ax, uid, now, {aid: palette(k) for k, aid in enumerate(ids)}, position)
    return ax.render(overlay=overlay) + _time_slider_controls(uid, t[payload["index"]], payload)


SLIDER_TIMES_MAX = 400  # time points embedded for the plane's time slider: keeps the page small
HEADING_PX = 14.0       # length of the heading line drawn at the slider's time (pixels)


def _time_slider_overlay(m: ReportData, ax: Axes, uid: str, ids: list[int], colors: dict[int, str],
                         position: dict[int, tuple[int, int]]) -> tuple[str, dict]:
    """SVG of each agent's marker (and heading line) at the first slider time, and the slider's payload.

    The payload holds, per agent, the pixel coordinates ``x``, ``y`` (shape (n_times,), None where
    not finite) and, for agents with a heading state, the heading ``theta`` (radians) at the
    decimated sample indices ``index`` (at most :data:`SLIDER_TIMES_MAX`). Pixel coordinates: the
    page's script moves the markers without knowing the plot's data-to-pixel transform.
    """
    n = len(m.t())
    index = np.unique(np.linspace(0, n - 1, min(n, SLIDER_TIMES_MAX)).astype(int))

    def listed(a: np.ndarray, digits: int) -> list[float | None]:
        return [json_number(round(float(v), digits), NonFinite.NULL) for v in a.tolist()]

    agents, svg = [], ['<g class="plane-now">']
    for aid in ids:
        xy = m.x_cols(list(position[aid]))[index]
        px, py = ax.to_pixels(xy[:, 0], xy[:, 1])
        entry: dict = {"id": int(aid), "x": listed(px, 1), "y": listed(py, 1)}
        hc = m.heading_column(aid)
        if hc is not None:
            entry["theta"] = listed(m.x_cols([hc])[index, 0], 3)
        agents.append(entry)
        x0, y0 = entry["x"][0], entry["y"][0]
        hidden = ' visibility="hidden"' if x0 is None or y0 is None else ""
        x0, y0 = x0 or 0.0, y0 or 0.0
        col = colors[aid]
        if "theta" in entry:
            th = entry["theta"][0] or 0.0
            svg.append(f'<line class="plane-now-heading" id="plane-heading-{uid}-{aid}" data-agent="{aid}" '
                       f'x1="{x0}" y1="{y0}" x2="{round(x0 + HEADING_PX * math.cos(th), 1)}" '
                       f'y2="{round(y0 - HEADING_PX * math.sin(th), 1)}" stroke="{col}" stroke-width="2.2" '
                       f'stroke-linecap="round"{hidden}/>')
        svg.append(f'<circle class="plane-now-marker" id="plane-marker-{uid}-{aid}" data-agent="{aid}" '
                   f'cx="{x0}" cy="{y0}" r="6" fill="{col}" fill-opacity="0.85" stroke="#fff" '
                   f'stroke-width="1.5"{hidden}/>')
    svg.append("</g>")
    return "".join(svg), {"index": index, "agents": agents, "heading_px": HEADING_PX}


def _time_slider_controls(uid: str, times: np.ndarray, payload: dict) -> str:
    """The range input, the "t = ..." readout and the embedded JSON the page's script reads.

    The JSON script has class ``plane-time-data``: the page's other JSON scripts are table payloads.
    """
    data = {"svg": uid, "t": [round(float(v), 6) for v in times.tolist()], "agents": payload["agents"],
            "heading_px": payload["heading_px"]}
    text = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return (f'<div class="plane-time"><label for="plane-time-{uid}">time</label> '
            f'<input type="range" id="plane-time-{uid}" class="plane-time-range" min="0" '
            f'max="{len(times) - 1}" step="1" value="0" data-source="plane-time-data-{uid}">'
            f' <output id="plane-time-readout-{uid}" for="plane-time-{uid}">t = {float(times[0]):.4g}</output>'
            f'<script type="application/json" class="plane-time-data" id="plane-time-data-{uid}">{text}</script></div>')
