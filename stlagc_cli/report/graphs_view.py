"""Inline-SVG drawings of the four graphs: task dependency G^t, communication G^c,
dynamical coupling G^a and the cluster interconnection graph.

Layout is deterministic and chosen from the graph: when the links of the three agent graphs
together form paths (a chain, a platoon), the agents sit on lines in path order (snaking
over rows of ``PER_ROW``); otherwise they sit on one circle ordered by (cluster, id), each
cluster an arc (drawn as a faint band in its colour). Either way the same agent is at the
same place in all three agent graphs; the cluster graph chooses its own layout the same
way. Directed edges get arrowheads; a reciprocal pair is drawn as two arcs. Past
``FULL_MAX`` agents a panel shows a neighbourhood (the focus agents and their 1-hop
neighbours in all three graphs) instead of a hairball; the cluster graph is drawn whole up
to ``FULL_MAX`` clusters.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from collections.abc import Set as AbstractSet
from dataclasses import dataclass
from html import escape

import numpy as np

from ..wording import plural
from .report_data import ReportData
from .svg import INK, MUTED, num, palette

FULL_MAX = 40        # draw a whole graph up to this many nodes
VIEW_MAX = 36        # cap of a neighbourhood view
NODE_R = 11.0


@dataclass
class View:
    nodes: list[int]            # agent ids (or cluster numbers), in layout order
    total: int                  # nodes in the whole graph
    partial: bool               # a neighbourhood, not the whole graph
    hidden: set[int]            # shown nodes with edges to nodes not shown
    focus: set[int]


def _induced(edges: np.ndarray, nodes: np.ndarray) -> np.ndarray:
    if not len(edges) or not len(nodes):
        return edges[:0]
    keep = np.isin(edges[:, 0], nodes) & np.isin(edges[:, 1], nodes)
    return edges[keep]


def _cluster_or(m: ReportData, aid: int, default):
    k = m.cluster(aid)
    return default if k is None else k


def agent_view(m: ReportData) -> View:
    all_edges = [m.edges[k] for k in ("task", "communication", "coupling") if len(m.edges[k])]
    key = lambda i: (_cluster_or(m, i, 1 << 30), i)  # noqa: E731
    if m.n_agents <= FULL_MAX:
        ids = m.cols.ids.tolist()
        return View(_best_order(m, ids, [], key), len(ids), False, set(), set(m.focus))
    focus = [i for i in m.focus if m.has_agent(i)][:VIEW_MAX]
    chosen: list[int] = list(focus)
    fa = np.asarray(focus, dtype=np.int64)
    if all_edges:
        e = np.concatenate(all_edges)
        for f in focus:  # neighbours of each focus agent, nearest ids first
            nb = np.concatenate([e[e[:, 0] == f, 1], e[e[:, 1] == f, 0]])
            nb = np.unique(nb[~np.isin(nb, fa)])
            nearest_first = sorted(nb.tolist(), key=lambda j: (abs(j - f), j))
            for j in nearest_first:
                if len(chosen) >= VIEW_MAX:
                    break
                if j not in chosen:
                    chosen.append(int(j))
        shown = np.asarray(chosen, dtype=np.int64)
        touch = np.isin(e[:, 0], shown) ^ np.isin(e[:, 1], shown)
        hidden = set(np.unique(np.where(np.isin(e[touch, 0], shown), e[touch, 0], e[touch, 1])).tolist())
    else:
        hidden = set()
    return View(_best_order(m, chosen, focus, key), m.n_agents, True, hidden, set(focus))


def _best_order(m: ReportData, ids: list[int], focus: list[int], key) -> list[int]:
    """The candidate circle order with the shortest edges (sum of circular distances):
    by (cluster, id), by id, or each focus agent amid its neighbours."""
    cands = [sorted(ids, key=key), sorted(ids)]
    if focus:
        rest, ego = set(ids) - set(focus), []
        e = np.concatenate([m.edges[k] for k in ("task", "communication", "coupling")])
        for f in focus:
            nb = set(e[e[:, 0] == f, 1].tolist()) | set(e[e[:, 1] == f, 0].tolist())
            mine = sorted(rest & nb)
            rest -= nb
            half = len(mine) // 2
            ego += mine[:half] + [f] + mine[half:]
        cands.append(ego + sorted(rest))
    nodes = np.asarray(ids, dtype=np.int64)
    e = np.concatenate([_induced(m.edges[k], nodes) for k in ("task", "communication", "coupling")])
    n = len(ids)
    best, best_cost = cands[0], None
    for order in cands:
        pos = {i: k for k, i in enumerate(order)}
        d = np.array([abs(pos[a] - pos[b]) for a, b in e.tolist() if a in pos and b in pos], dtype=float)
        cost = float(np.minimum(d, n - d).sum()) if len(d) else 0.0
        if best_cost is None or cost < best_cost - 1e-9:
            best, best_cost = order, cost
    return best


def cluster_view(m: ReportData) -> View:
    n = m.n_clusters()
    ks = list(range(n))
    focus = {k for k in (m.cluster(i) for i in m.focus) if k is not None}
    if n <= FULL_MAX:
        return View(ks, n, False, set(), focus)
    e = m.edges["cluster"]
    chosen = sorted(focus)[:VIEW_MAX]
    for f in list(chosen):
        nb: np.ndarray | list[int] = (np.unique(np.concatenate([e[e[:, 0] == f, 1], e[e[:, 1] == f, 0]]))
                                      if len(e) else [])
        for j in nb:
            if len(chosen) >= VIEW_MAX:
                break
            if int(j) not in chosen:
                chosen.append(int(j))
    shown = np.asarray(chosen, dtype=np.int64)
    hidden: set[int] = set()
    if len(e):
        touch = np.isin(e[:, 0], shown) ^ np.isin(e[:, 1], shown)
        hidden = set(np.unique(np.where(np.isin(e[touch, 0], shown), e[touch, 0], e[touch, 1])).tolist())
    return View(sorted(chosen), n, True, hidden, focus)


def _circle(n: int, r_node: float) -> tuple[float, list[tuple[float, float]], float]:
    radius = max(95.0, n * (2 * r_node + 24) / (2 * math.pi))
    size = 2 * radius + 2 * r_node + 64
    c = size / 2
    if n == 1:
        return size, [(c, c)], radius
    a0 = math.pi if n == 2 else -math.pi / 2  # two nodes side by side, else start at the top
    pts = [(c + radius * math.cos(a0 + 2 * math.pi * k / n),
            c + radius * math.sin(a0 + 2 * math.pi * k / n)) for k in range(n)]
    return size, pts, radius


PER_ROW = 8  # nodes per row of a line layout; longer paths snake back and forth


def path_orders(nodes: Sequence[int], edges: np.ndarray) -> list[list[int]] | None:
    """When the undirected union of ``edges`` among ``nodes`` has an edge and every
    connected component is a path (or a lone node), the components, each in path order
    from an end; else None (a ring, a tree, anything with a cycle or a branch)."""
    index = {int(i): k for k, i in enumerate(nodes)}
    pairs = {(min(a, b), max(a, b)) for a, b in np.asarray(edges, dtype=np.int64).reshape(-1, 2).tolist()
             if a != b and a in index and b in index}
    if not pairs:
        return None
    nbrs: dict[int, list[int]] = {int(i): [] for i in nodes}
    for a, b in pairs:
        nbrs[a].append(b)
        nbrs[b].append(a)
    if any(len(v) > 2 for v in nbrs.values()):
        return None
    seen: set[int] = set()
    orders = []
    for start in sorted(nbrs, key=lambda i: (len(nbrs[i]) != 1, index[i])):  # path ends first
        if start in seen:
            continue
        if len(nbrs[start]) == 2:  # every node of this component has two neighbours: a cycle
            return None
        order, prev, cur = [start], None, start
        seen.add(start)
        while True:
            nxt = [j for j in nbrs[cur] if j != prev]
            if not nxt:
                break
            prev, cur = cur, nxt[0]
            order.append(cur)
            seen.add(cur)
        orders.append(order)
    orders.sort(key=lambda o: min(index[i] for i in o))
    return orders


def _line(orders: list[list[int]], r_node: float) -> tuple[float, float, dict[int, tuple[float, float]]]:
    """Positions of a line layout: the paths one after another (a free slot between two),
    ``PER_ROW`` slots a row, every other row right to left so a path never jumps."""
    slots: list[int | None] = []
    for k, order in enumerate(orders):
        if k:
            slots.append(None)
        slots.extend(order)
    step = 2 * r_node + 34
    per_row = min(PER_ROW, len(slots))
    rows = -(-len(slots) // per_row)
    pad = r_node + 24
    width, height = 2 * pad + step * (per_row - 1), 2 * pad + step * 0.8 * (rows - 1)
    pos = {}
    for k, node in enumerate(slots):
        row, col = divmod(k, per_row)
        if row % 2:
            col = per_row - 1 - col
        if node is not None:
            pos[node] = (pad + step * col, pad + step * 0.8 * row)
    return width, height, pos


def _edge_path(p, q, r0: float, r1: float, bend: float) -> str:
    (x0, y0), (x1, y1) = p, q
    dx, dy = x1 - x0, y1 - y0
    d = math.hypot(dx, dy) or 1.0
    nx, ny = -dy / d, dx / d
    cx, cy = (x0 + x1) / 2 + nx * bend, (y0 + y1) / 2 + ny * bend

    def pull(ax, ay, bx, by, r):  # move a towards b by r
        ux, uy = bx - ax, by - ay
        L = math.hypot(ux, uy) or 1.0
        return ax + ux / L * r, ay + uy / L * r

    sx, sy = pull(x0, y0, cx, cy, r0)
    ex, ey = pull(x1, y1, cx, cy, r1)
    if bend == 0:
        return f"M{num(sx)},{num(sy)} {num(ex)},{num(ey)}"
    return f"M{num(sx)},{num(sy)}Q{num(cx)},{num(cy)} {num(ex)},{num(ey)}"


@dataclass(frozen=True)
class EdgeStyle:
    """How one graph's edges are drawn: arrowheads (``directed``), a dash pattern (None:
    solid), their colour, and the graph's name in ``data-graph`` (``kind``)."""

    directed: bool
    dash: str | None = None
    colour: str = "#555"
    kind: str = ""


@dataclass(frozen=True)
class NodeStyle:
    """How a panel's nodes are drawn and placed: fill colour, label (default: the node),
    a line below (None: none), radius (None: one size fitting the longest label); the nodes
    ringed as hidden neighbours or as the focus; ``arcs``, (first, last, colour) runs of
    layout positions banded on a circle; ``layout_edges`` (default: the panel's edges) decide
    the layout, so that the three agent graphs of one scenario put every agent at the same place."""

    colour_of: Callable[[int], str]
    label_of: Callable[[int], str] | None = None
    sub_of: Callable[[int], str] | None = None
    radius_of: Callable[[int], float] | None = None
    hidden: AbstractSet[int] = frozenset()
    focus: AbstractSet[int] = frozenset()
    arcs: Sequence[tuple[int, int, str]] = ()
    layout_edges: np.ndarray | None = None


def draw(uid: str, title: str, nodes: Sequence[int], edges: np.ndarray, edge_style: EdgeStyle,
         node_style: NodeStyle) -> str:
    """One graph panel (an ``<svg>``) of ``nodes`` and ``edges`` (``(E, 2)``) in the given styles."""
    directed, dash, edge_colour, kind = edge_style.directed, edge_style.dash, edge_style.colour, edge_style.kind
    colour_of, sub_of, radius_of = node_style.colour_of, node_style.sub_of, node_style.radius_of
    hidden, focus, arcs, layout_edges = node_style.hidden, node_style.focus, node_style.arcs, node_style.layout_edges
    label_of = node_style.label_of or (lambda i: str(i))
    longest = max((len(label_of(i)) for i in nodes), default=1)
    r_node = max(NODE_R, 3.3 * longest + 4)
    if radius_of is not None and nodes:
        r_node = max(radius_of(i) for i in nodes)
    # A graph whose links form paths (a chain, a platoon) is drawn as lines; any other on a circle.
    orders = path_orders(nodes, layout_edges if layout_edges is not None else edges)
    if orders is not None:
        size, H, pos = _line(orders, r_node * (1.1 if radius_of is not None else 1.0))
        arcs = ()  # cluster bands follow the circle; in a line the node colours show the clusters
        layout = "line"
    else:
        size, pts, R = _circle(len(nodes), r_node * (1.1 if radius_of is not None else 1.0))
        pos = {i: pts[k] for k, i in enumerate(nodes)}
        H = size
        layout = "circle"
    rad = {i: (radius_of(i) if radius_of else r_node) for i in nodes}
    plain_title = title.replace("^{", "").replace("}", "")
    o = [f'<svg class="graph-svg" id="{uid}" data-graph="{escape(kind)}" data-layout="{layout}" '
         f'viewBox="0 0 {num(size)} {num(H)}" '
         f'width="{num(size)}" height="{num(H)}" role="img" aria-label="{escape(plain_title)}">',
         f'<defs><marker id="arr-{uid}" viewBox="0 0 10 10" refX="9" refY="5" markerWidth="8" '
         f'markerHeight="8" markerUnits="userSpaceOnUse" orient="auto">'
         f'<path d="M0,0L10,5L0,10z" fill="{edge_colour}"/></marker></defs>',
         '<g>']
    c = size / 2
    for a, b, col in arcs:  # cluster bands along the circle
        if len(nodes) < 2:
            break
        a0 = math.pi if len(nodes) == 2 else -math.pi / 2
        ang = lambda k, a0=a0: a0 + 2 * math.pi * k / len(nodes)  # noqa: E731
        pad = min((2 * math.pi / len(nodes)) * 0.32, (r_node + 5) / R)
        t0, t1 = ang(a) - pad, ang(b) + pad
        x0, y0 = c + R * math.cos(t0), c + R * math.sin(t0)
        x1, y1 = c + R * math.cos(t1), c + R * math.sin(t1)
        large = 1 if (t1 - t0) > math.pi else 0
        o.append(f'<path d="M{num(x0)},{num(y0)}A{num(R)},{num(R)} 0 {large} 1 {num(x1)},{num(y1)}" '
                 f'fill="none" stroke="{col}" stroke-opacity="0.16" stroke-width="{num(2 * r_node + 10)}" '
                 f'stroke-linecap="round"/>')
    if len(edges):
        pairs = {(int(a), int(b)) for a, b in edges.tolist() if a != b and a in pos and b in pos}
        if not directed:
            pairs = {(min(a, b), max(a, b)) for a, b in pairs}
        sd = f' stroke-dasharray="{dash}"' if dash else ""
        mk = f' marker-end="url(#arr-{uid})"' if directed else ""
        o.append(f'<g fill="none" stroke="{edge_colour}" stroke-width="1.3"{sd}{mk}>')
        for a, b in sorted(pairs):
            bend = 14.0 if directed and (b, a) in pairs else 0.0
            o.append(f'<path d="{_edge_path(pos[a], pos[b], rad[a] + 1, rad[b] + (2 if directed else 1), bend)}"/>')
        o.append("</g>")
    for i in nodes:
        x, y = pos[i]
        r = rad[i]
        ring = ""
        if i in hidden:
            ring += (f'<circle cx="{num(x)}" cy="{num(y)}" r="{num(r + 4)}" fill="none" '
                     f'stroke="#9aa3ad" stroke-width="0.9" stroke-dasharray="2 2"/>')
        if i in focus:
            ring += (f'<circle cx="{num(x)}" cy="{num(y)}" r="{num(r + 2.5)}" fill="none" '
                     f'stroke="{INK}" stroke-width="1.6"/>')
        lab = label_of(i)
        fs = 10 if len(lab) <= 3 else 9
        o.append(f'<g class="node" data-node="{i}">{ring}<circle cx="{num(x)}" cy="{num(y)}" r="{num(r)}" '
                 f'fill="{colour_of(i)}" stroke="#fff" stroke-width="1.5"/>'
                 f'<text x="{num(x)}" y="{num(y + fs * 0.36)}" text-anchor="middle" font-size="{fs}" '
                 f'font-weight="600" fill="#fff">{escape(lab)}</text>')
        if sub_of is not None:
            o.append(f'<text x="{num(x)}" y="{num(y + r + 12)}" text-anchor="middle" font-size="9.5" '
                     f'fill="{MUTED}">{escape(sub_of(i))}</text>')
        o.append("</g>")
    o.append("</g></svg>")
    return "".join(o)


def _cluster_arcs(m: ReportData, nodes: Sequence[int]) -> list[tuple[int, int, str]]:
    """Bands behind runs of one cluster, when every cluster is one run of the circle."""
    of = [m.cluster(i) for i in nodes]
    runs = [of[k] for k in range(len(nodes)) if k == 0 or of[k] != of[k - 1]]
    if len(runs) != len(set(runs)) or len(runs) == len(nodes) > 2:
        return []
    arcs = []
    start = 0
    for k in range(1, len(nodes) + 1):
        if k == len(nodes) or of[k] != of[start]:
            cl = of[start]
            if cl is not None:
                arcs.append((start, k - 1, palette(cl)))
            start = k
    return arcs


def _members_text(members: Sequence[int], limit: int = 6) -> str:
    if len(members) <= limit:
        return "{" + ", ".join(str(i) for i in members) + "}"
    return "{" + ", ".join(str(i) for i in members[:3]) + ", \u2026}"


def _agent_panels(m: ReportData, uid) -> tuple[View, list[tuple[str, str, str, str]]]:
    view = agent_view(m)
    colour = lambda i: palette(_cluster_or(m, i, 9))  # noqa: E731
    arcs = _cluster_arcs(m, view.nodes)
    nodes = np.asarray(view.nodes, dtype=np.int64)
    union = np.concatenate([_induced(m.edges[k], nodes) for k in ("task", "communication", "coupling")])
    # the three agent graphs share one layout and one colouring
    common = NodeStyle(colour, hidden=view.hidden, focus=view.focus if view.partial else set(), arcs=arcs,
                       layout_edges=union)
    return view, [
        ("graph-task", "Task dependency G<sup>t</sup>",
         draw(uid(), "Task dependency G^{t}", view.nodes, _induced(m.edges["task"], nodes),
              EdgeStyle(directed=True, kind="task"), common),
         "Arrow i \u2192 j: the task \u03c6<sub>i</sub> reads agent j's state. Colours: clusters."),
        ("graph-communication", "Communication G<sup>c</sup>",
         draw(uid(), "Communication G^{c}", view.nodes, _induced(m.edges["communication"], nodes),
              EdgeStyle(directed=False, colour="#4d4d4d", kind="communication"), common),
         "Solid lines: communication links (undirected)."),
        ("graph-coupling", "Dynamical coupling G<sup>a</sup>",
         draw(uid(), "Dynamical coupling G^{a}", view.nodes, _induced(m.edges["coupling"], nodes),
              EdgeStyle(directed=True, dash="2.5 3", colour="#a23b3b", kind="coupling"), common),
         "Dotted arrow j \u2192 i: agent j's state enters agent i's dynamics."),
    ]


def _cluster_panel(m: ReportData, uid, cv: View, clusters: list) -> tuple[str, str, str, str]:
    sizes = [len(c) for c in clusters]
    biggest = max(sizes, default=1)
    cg = m.check.get("cluster_graph") or {}
    cyc = cg.get("cyclic")
    ctitle = "Cluster interconnection" + ("" if cyc is None else (" (cyclic)" if cyc else " (acyclic, a DAG)"))
    cl_svg = draw(
        uid(), ctitle, cv.nodes, _induced(m.edges["cluster"], np.asarray(cv.nodes, dtype=np.int64)),
        EdgeStyle(directed=True, dash="2.5 3", colour="#a23b3b", kind="cluster"),
        NodeStyle(palette, label_of=lambda k: str(k + 1),  # I_1, I_2, ... as the CLI numbers them
                  sub_of=lambda k: (_members_text(clusters[k]) if sizes[k] <= 6 else f"{sizes[k]:,} agents"),
                  radius_of=lambda k: 13 + 13 * math.sqrt(sizes[k] / biggest) if biggest else 14,
                  hidden=cv.hidden, focus=cv.focus if cv.partial else set()))
    return ("graph-cluster", escape(ctitle), cl_svg,
            "Node k: cluster I<sub>k</sub> (a weakly connected component of G<sup>t</sup>); "
            "dotted arrow k \u2192 l: some agent of I<sub>k</sub> enters the dynamics of I<sub>l</sub>.")


def _unlisted_note(m: ReportData, cluster_drawn: bool) -> str:
    """What a page of a check.json without edge lists shows instead of the agent graphs."""
    sizes = m.check.get("cluster_sizes") or {}
    spread = (f" of {sizes.get('min'):,} to {sizes.get('max'):,} agents"
              if isinstance(sizes.get("min"), int) and isinstance(sizes.get("max"), int) else "")
    return (f'<p class="note" id="graphs-unlisted">{m.n_agents:,} agents: <code>check.json</code> does not list '
            f'the edges of graphs this large, so the agent graphs are not drawn. G<sup>t</sup> has '
            f'{m.edge_count("task"):,} edges, G<sup>c</sup> {m.edge_count("communication"):,} and '
            f'G<sup>a</sup> {m.edge_count("coupling"):,}; {plural(m.n_clusters(), "cluster", grouped=True)}{spread}'
            + ("" if cluster_drawn else ", whose interconnection graph is not listed either")
            + ". To see a neighbourhood, report a smaller instance of the scenario (<code>--set</code>).</p>")


def graphs_section(m: ReportData, uid) -> str:
    """HTML of the graphs section; ``uid`` yields unique element ids."""
    panels: list[tuple[str, str, str, str]] = []
    view = None
    if m.graphs_listed:
        view, panels = _agent_panels(m, uid)
    clusters = m.cluster_members()
    cluster_drawn = (m.graphs_listed or (m.check.get("cluster_graph") or {}).get("edges") is not None
                     and m.n_clusters() <= FULL_MAX)
    cv = cluster_view(m)
    if cluster_drawn:
        panels.append(_cluster_panel(m, uid, cv, clusters))
    o = ['<section id="graphs"><h2>Graphs</h2>']
    if view is None:
        o.append(_unlisted_note(m, cluster_drawn))
    elif view.partial:
        shown = ", ".join(str(i) for i in sorted(view.focus))
        o.append(f'<p class="note">{view.total:,} agents: the agent graphs show a neighbourhood — the '
                 f'focus agents ({escape(shown)}, ringed) and their 1-hop neighbours in G<sup>t</sup>, '
                 f'G<sup>c</sup> and G<sup>a</sup>: {len(view.nodes)} of {view.total:,} agents. '
                 f'A dashed ring marks an agent with edges to agents not shown.</p>')
    if cv.partial and cluster_drawn:
        o.append(f'<p class="note">{cv.total:,} clusters: the cluster graph shows the focus agents\' '
                 f'clusters and their neighbours ({len(cv.nodes)} of {cv.total:,}).</p>')
    if panels:
        o.append(f'<div class="graph-grid{" wide" if view is not None and len(view.nodes) > 14 else ""}">')
        for pid, title, svg_text, caption in panels:
            o.append(f'<figure class="graph" id="{pid}"><h4 class="gtitle">{title}</h4>{svg_text}'
                     f'<figcaption>{caption}</figcaption></figure>')
        o.append("</div>")
    o.append(_cluster_legend(m, clusters))
    o.append("</section>")
    return "".join(o)


def _cluster_legend(m: ReportData, clusters: list) -> str:
    items = []
    for k, members in enumerate(clusters[:12]):
        items.append(f'<span class="chip"><i style="background:{palette(k)}"></i>'
                     f'I<sub>{k + 1}</sub> = {escape(_members_text(members, 8))} '
                     f'<span class="muted">({len(members):,})</span></span>')
    more = f'<span class="muted">… and {len(clusters) - 12:,} more clusters</span>' if len(clusters) > 12 else ""
    return f'<div class="legend-row">{"".join(items)}{more}</div>'
