"""Hand-written SVG plotting primitives: axes with ticks, legends, lines, bands, markers.

Everything here returns SVG *text*; nothing is rasterised. Coordinates are rounded to
0.1 px and polylines are decimated to ``MAX_POINTS`` points (min/max per bucket, which
keeps the envelope of a curve), so a plot stays sharp at any zoom and costs a few kB.

Text may use a tiny markup: ``x_{i}`` is a subscript and ``x^{i}`` a superscript.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from html import escape

import numpy as np

MAX_POINTS = 400

#: categorical palette (Tableau 10): clusters in graphs, agents on the plane, components.
PALETTE = (
    "#4e79a7", "#f28e2b", "#e15759", "#59a14f", "#b07aa1",
    "#76b7b2", "#edc948", "#ff9da7", "#9c755f", "#7f7f7f",
)
INK = "#222"
MUTED = "#666"
GRID = "#e6e6e6"
AXIS = "#888"
FONT = 11  # px
CHAR_W = 0.6 * FONT  # rough advance of one character, for layout only

_MARKUP = re.compile(r"([_^])\{([^}]*)\}")


def palette(i: int) -> str:
    return PALETTE[i % len(PALETTE)]


def num(v: float) -> str:
    """A coordinate rounded to 0.1 with no trailing ``.0``."""
    s = f"{v:.1f}"
    if s.endswith(".0"):
        s = s[:-2]
    return "0" if s == "-0" else s


def text_markup(s: str, size: float = FONT) -> str:
    """Escape ``s`` and turn ``_{..}``/``^{..}`` into sub/superscript tspans."""
    out: list[str] = []
    pos = 0
    small = num(size * 0.75)
    shift = 0.0  # current baseline offset; dy only acts on a tspan's first character

    def plain(txt: str) -> None:
        nonlocal shift
        if not txt:
            return
        if shift:
            out.append(f'<tspan dy="{num(-shift)}">{escape(txt)}</tspan>')
            shift = 0.0
        else:
            out.append(escape(txt))

    for m in _MARKUP.finditer(s):
        plain(s[pos:m.start()])
        want = size * (0.3 if m.group(1) == "_" else -0.4)
        out.append(f'<tspan dy="{num(want - shift)}" font-size="{small}">{escape(m.group(2))}</tspan>')
        shift = want
        pos = m.end()
    plain(s[pos:])
    return "".join(out)


def text_width(s: str, size: float = FONT) -> float:
    """Approximate advance of ``s`` (sans-serif, ~0.58 em a character; scripts are smaller)."""
    scripts = sum(len(m.group(2)) for m in _MARKUP.finditer(s))
    plain = len(_MARKUP.sub("", s))
    return (plain + 0.75 * scripts) * size * 0.58


def nice_step(span: float, n: int = 5) -> float:
    if not math.isfinite(span) or span <= 0:
        return 1.0
    raw = span / max(n, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    for m in (1.0, 2.0, 2.5, 5.0, 10.0):
        if raw <= m * mag * (1 + 1e-9):
            return m * mag
    return 10.0 * mag


def nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    step = nice_step(hi - lo, n)
    digits = max(0, 2 - math.floor(math.log10(step)))
    i0 = math.ceil(lo / step - 1e-9)
    ticks = []
    for k in range(50):
        v = round((i0 + k) * step, digits)
        if v > hi + step * 1e-9:
            break
        ticks.append(0.0 if v == 0 else v)
    return ticks


def fmt_tick(v: float, step: float) -> str:
    if v == 0:
        return "0"
    if abs(v) >= 1e5 or abs(step) < 1e-4:
        return f"{v:.3g}"
    decimals = 0
    while decimals < 6 and abs(round(step, decimals) - step) > abs(step) * 1e-6:
        decimals += 1
    return f"{v:.{decimals}f}".replace("-", "\u2212")


def decimate(x: np.ndarray, y: np.ndarray, max_points: int = MAX_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` samples of (x, y): first, last and min/max of each bucket."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    k = len(x)
    if k <= max_points:
        return x, y
    nb = max(1, (max_points - 2) // 2)
    edges = np.linspace(1, k - 1, nb + 1).astype(int)
    keep = [0]
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        seg = y[a:b]
        finite = np.isfinite(seg)
        if not finite.any():
            keep.append(a)
            continue
        if not finite.all():  # keep the break visible
            keep.append(a + int(np.argmin(finite)))
        s = np.where(finite, seg, np.nan)
        i, j = a + int(np.nanargmin(s)), a + int(np.nanargmax(s))
        keep.extend((i, j) if i <= j else (j, i))
    keep.append(k - 1)
    idx = np.unique(np.asarray(keep))
    return x[idx], y[idx]


def path_d(px: np.ndarray, py: np.ndarray) -> str:
    """SVG path data through pixel points, broken at non-finite values, duplicates dropped."""
    parts: list[str] = []
    pen_down = False
    last = None
    rx = np.round(px, 1)
    ry = np.round(py, 1)
    for a, b in zip(rx.tolist(), ry.tolist()):
        if not (math.isfinite(a) and math.isfinite(b)):
            pen_down = False
            continue
        pt = (a, b)
        if pen_down and pt == last:
            continue
        parts.append(("M" if not pen_down else " ") + num(a) + "," + num(b))
        pen_down = True
        last = pt
    return "".join(parts)


@dataclass
class _Op:
    kind: str
    data: dict
    label: str | None = None
    legend: dict | None = None


@dataclass
class Axes:
    """One 2-D plot. Add drawing operations, then :meth:`render` to SVG text."""

    uid: str
    width: float = 380
    height: float = 250
    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    equal: bool = False
    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None
    legend_rows: int = 0  # reserve at least this many legend rows (aligns plots side by side)
    ops: list[_Op] = field(default_factory=list)
    _xs: list[float] = field(default_factory=list)
    _ys: list[float] = field(default_factory=list)

    # ---- data extents -------------------------------------------------
    def _extent(self, xs=None, ys=None) -> None:
        for arr, acc in ((xs, self._xs), (ys, self._ys)):
            if arr is None:
                continue
            a = np.asarray(arr, dtype=float).ravel()
            a = a[np.isfinite(a)]
            if a.size:
                acc.extend((float(a.min()), float(a.max())))

    # ---- drawing operations ------------------------------------------
    def line(self, x, y, *, color: str, width: float = 1.6, dash: str | None = None,
             label: str | None = None, opacity: float = 1.0) -> None:
        x, y = decimate(x, y)
        self._extent(x, y)
        self.ops.append(_Op("line", dict(x=x, y=y, color=color, width=width, dash=dash,
                                         opacity=opacity), label,
                            dict(kind="line", color=color, width=width, dash=dash)))

    def band(self, x, lo, hi, *, color: str, opacity: float = 0.18, label: str | None = None) -> None:
        x = np.asarray(x, dtype=float)
        if len(x) > MAX_POINTS:
            idx = np.unique(np.linspace(0, len(x) - 1, MAX_POINTS).astype(int))
            x, lo, hi = x[idx], np.asarray(lo)[idx], np.asarray(hi)[idx]
        self._extent(x, lo)
        self._extent(None, hi)
        self.ops.append(_Op("band", dict(x=x, lo=np.asarray(lo, float), hi=np.asarray(hi, float),
                                         color=color, opacity=opacity), label,
                            dict(kind="box", color=color, opacity=opacity)))

    def hspan(self, y0: float, y1: float, *, color: str, opacity: float = 0.15,
              label: str | None = None) -> None:
        self._extent(None, [y0, y1])
        self.ops.append(_Op("hspan", dict(y0=y0, y1=y1, color=color, opacity=opacity), label,
                            dict(kind="box", color=color, opacity=opacity)))

    def hline(self, y: float, *, color: str, width: float = 1.2, dash: str | None = None,
              label: str | None = None, extent: bool = True) -> None:
        if extent:
            self._extent(None, [y])
        self.ops.append(_Op("hline", dict(y=y, color=color, width=width, dash=dash), label,
                            dict(kind="line", color=color, width=width, dash=dash)))

    def vline(self, x: float, *, color: str, width: float = 1.0, dash: str | None = "4 3",
              text: str | None = None, label: str | None = None, text_at: str = "bottom") -> None:
        self.ops.append(_Op("vline", dict(x=x, color=color, width=width, dash=dash, text=text,
                                          text_at=text_at),
                            label, dict(kind="line", color=color, width=width, dash=dash)))

    def markers(self, x, y, *, color: str, shape: str = "circle", size: float = 4.0,
                filled: bool = True, angle=None, label: str | None = None) -> None:
        x = np.atleast_1d(np.asarray(x, float))
        y = np.atleast_1d(np.asarray(y, float))
        self._extent(x, y)
        ang = None if angle is None else np.atleast_1d(np.asarray(angle, float))
        self.ops.append(_Op("markers", dict(x=x, y=y, color=color, shape=shape, size=size,
                                            filled=filled, angle=ang), label,
                            dict(kind="marker", color=color, shape=shape, filled=filled)))

    def segments(self, segs: Sequence[tuple[float, float, float, float]], *, color: str,
                 width: float = 1.0, dash: str | None = None, opacity: float = 1.0,
                 label: str | None = None) -> None:
        if segs:
            a = np.asarray(segs, float)
            self._extent(a[:, [0, 2]], a[:, [1, 3]])
        self.ops.append(_Op("segments", dict(segs=list(segs), color=color, width=width, dash=dash,
                                             opacity=opacity), label,
                            dict(kind="line", color=color, width=width, dash=dash)))

    def labels(self, x, y, texts, *, color: str, dx: float = 6.0, dy: float = -6.0) -> None:
        """Text at data points, offset by (dx, dy) pixels."""
        self._extent(x, y)
        self.ops.append(_Op("labels", dict(x=np.asarray(x, float), y=np.asarray(y, float),
                                           texts=list(texts), color=color, dx=dx, dy=dy)))

    def circle(self, cx: float, cy: float, r: float, *, color: str, dash: str | None = "3 2",
               label: str | None = None) -> None:
        self._extent([cx - r, cx + r], [cy - r, cy + r])
        self.ops.append(_Op("circle", dict(cx=cx, cy=cy, r=r, color=color, dash=dash), label,
                            dict(kind="ring", color=color)))

    # ---- rendering ------------------------------------------------------
    def _limits(self, acc: list[float], fixed, pad: float) -> tuple[float, float]:
        if fixed is not None:
            lo, hi = fixed
        elif acc:
            lo, hi = min(acc), max(acc)
            span = hi - lo
            if span <= 0:
                span = abs(lo) * 0.1 or 1.0
                lo, hi = lo - span / 2, hi + span / 2
            else:
                lo, hi = lo - pad * span, hi + pad * span
        else:
            lo, hi = 0.0, 1.0
        if hi <= lo:
            hi = lo + 1.0
        return lo, hi

    def _legend_rows(self, avail: float) -> list[list[tuple[dict, str, float]]]:
        rows: list[list[tuple[dict, str, float]]] = [[]]
        used = 0.0
        for op in self.ops:
            if not op.label:
                continue
            w = 22 + text_width(op.label) + 12
            if rows[-1] and used + w > avail:
                rows.append([])
                used = 0.0
            rows[-1].append((op.legend or {}, op.label, used))
            used += w
        return [r for r in rows if r]

    def _frame(self) -> tuple[float, float, float, float, float, float, float, float]:
        """The plot frame: (left, top, pw, ph, xlo, xhi, ylo, yhi) in pixels and data units."""
        W, H = self.width, self.height
        left, right, bottom = 52.0, 12.0, 38.0
        top = 8.0 + (18.0 if self.title else 0.0)
        rows = max(len(self._legend_rows(W - left - right)), self.legend_rows)
        top += 16.0 * rows + (4.0 if rows else 0.0)
        pw, ph = W - left - right, H - top - bottom
        xlo, xhi = self._limits(self._xs, self.xlim, 0.0 if not self.equal else 0.06)
        ylo, yhi = self._limits(self._ys, self.ylim, 0.06)
        if self.equal:  # same data-per-pixel on both axes
            sx, sy = (xhi - xlo) / pw, (yhi - ylo) / ph
            if sx > sy:
                c, half = (ylo + yhi) / 2, sx * ph / 2
                ylo, yhi = c - half, c + half
            else:
                c, half = (xlo + xhi) / 2, sy * pw / 2
                xlo, xhi = c - half, c + half
        return left, top, pw, ph, xlo, xhi, ylo, yhi

    def to_pixels(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Data coordinates (any shape) to the SVG pixel coordinates :meth:`render` draws them at.

        Valid once every drawing operation is added (the limits and the legend depend on them).
        """
        left, top, pw, ph, xlo, xhi, ylo, yhi = self._frame()
        px = left + (np.asarray(x, float) - xlo) / (xhi - xlo) * pw
        py = top + (1.0 - (np.asarray(y, float) - ylo) / (yhi - ylo)) * ph
        return px, py

    def render(self, css_class: str = "plot-svg", overlay: str = "") -> str:
        """The SVG text; ``overlay`` is SVG drawn last inside the clipped data area (pixel coordinates)."""
        W, H = self.width, self.height
        left, top, pw, ph, xlo, xhi, ylo, yhi = self._frame()
        legend_top = 8.0 + (18.0 if self.title else 0.0)
        legend = self._legend_rows(W - left - 12.0)

        def X(v):
            return left + (np.asarray(v, float) - xlo) / (xhi - xlo) * pw

        def Y(v):
            return top + (1.0 - (np.asarray(v, float) - ylo) / (yhi - ylo)) * ph

        clip = f"clip-{self.uid}"
        o: list[str] = [
            f'<svg class="{css_class}" id="{self.uid}" '
            f'viewBox="0 0 {num(W)} {num(H)}" width="{num(W)}" height="{num(H)}" role="img" '
            f'aria-label="{escape(_MARKUP.sub(lambda m: m.group(2), self.title or "plot"))}">',
            f'<defs><clipPath id="{clip}"><rect x="{num(left)}" y="{num(top)}" width="{num(pw)}" '
            f'height="{num(ph)}"/></clipPath></defs>',
        ]
        if self.title:
            o.append(f'<text x="{num(left)}" y="{num(8 + FONT + 1)}" class="ptitle">'
                     f'{text_markup(self.title, FONT + 1)}</text>')
        # grid + ticks
        xt, yt = nice_ticks(xlo, xhi, 6), nice_ticks(ylo, yhi, 5)
        xs = nice_step(xhi - xlo, 6)
        ys = nice_step(yhi - ylo, 5)
        g = [f'<g class="grid" stroke="{GRID}" stroke-width="1">']
        for v in xt:
            grid_x = num(float(X(v)))  # already formatted: the SVG text of the coordinate
            g.append(f'<line x1="{grid_x}" y1="{num(top)}" x2="{grid_x}" y2="{num(top + ph)}"/>')
        for v in yt:
            grid_y = num(float(Y(v)))
            g.append(f'<line x1="{num(left)}" y1="{grid_y}" x2="{num(left + pw)}" y2="{grid_y}"/>')
        g.append("</g>")
        o.extend(g)
        o.append(f'<rect x="{num(left)}" y="{num(top)}" width="{num(pw)}" height="{num(ph)}" '
                 f'fill="none" stroke="{AXIS}" stroke-width="1"/>')
        t = [f'<g class="ticks" font-size="{FONT - 1}" fill="{MUTED}">']
        for v in xt:
            px = float(X(v))
            t.append(f'<line x1="{num(px)}" y1="{num(top + ph)}" x2="{num(px)}" '
                     f'y2="{num(top + ph + 4)}" stroke="{AXIS}"/>'
                     f'<text x="{num(px)}" y="{num(top + ph + 15)}" text-anchor="middle">'
                     f'{fmt_tick(v, xs)}</text>')
        for v in yt:
            py = float(Y(v))
            t.append(f'<line x1="{num(left - 4)}" y1="{num(py)}" x2="{num(left)}" y2="{num(py)}" '
                     f'stroke="{AXIS}"/><text x="{num(left - 6)}" y="{num(py + 3.5)}" '
                     f'text-anchor="end">{fmt_tick(v, ys)}</text>')
        t.append("</g>")
        o.extend(t)
        if self.xlabel:
            o.append(f'<text x="{num(left + pw / 2)}" y="{num(H - 6)}" text-anchor="middle" '
                     f'class="alabel">{text_markup(self.xlabel)}</text>')
        if self.ylabel:
            cy = top + ph / 2
            o.append(f'<text transform="translate(13 {num(cy)}) rotate(-90)" text-anchor="middle" '
                     f'class="alabel">{text_markup(self.ylabel)}</text>')
        # data
        o.append(f'<g clip-path="url(#{clip})">')
        for op in self.ops:
            o.append(self._render_op(op, X, Y, top, ph, left, pw))
        o.append(overlay)
        o.append("</g>")
        # vline labels outside the clip, above the frame
        for op in self.ops:
            if op.kind == "vline" and op.data.get("text") and xlo <= op.data["x"] <= xhi:
                px = float(X(op.data["x"]))
                ty = top + 11 if op.data.get("text_at") == "top" else top + ph - 5
                # A label that would run past the frame's right edge goes on the line's left.
                fits = px + 3 + text_width(op.data["text"], FONT - 1) <= left + pw
                anchor = "" if fits else ' text-anchor="end"'
                o.append(f'<text x="{num(px + 3 if fits else px - 3)}" y="{num(ty)}" font-size="{FONT - 1}"{anchor} '
                         f'fill="{op.data["color"]}">{text_markup(op.data["text"], FONT - 1)}</text>')
        # legend
        for r, row in enumerate(legend):
            y = legend_top + 11 + 16 * r
            for spec, label, x0 in row:
                x = left + x0
                o.append(_legend_symbol(spec, x, y - 4))
                o.append(f'<text x="{num(x + 22)}" y="{num(y)}" class="legend">'
                         f'{text_markup(label)}</text>')
        o.append("</svg>")
        return "".join(o)

    def _render_op(self, op: _Op, X, Y, top, ph, left, pw) -> str:
        d = op.data
        dash = f' stroke-dasharray="{d["dash"]}"' if d.get("dash") else ""
        if op.kind == "line":
            op_attr = f' stroke-opacity="{d["opacity"]}"' if d["opacity"] != 1 else ""
            return (f'<path d="{path_d(X(d["x"]), Y(d["y"]))}" fill="none" stroke="{d["color"]}" '
                    f'stroke-width="{d["width"]}" stroke-linejoin="round"{dash}{op_attr}/>')
        if op.kind == "band":
            px = X(d["x"])
            ok = np.isfinite(d["lo"]) & np.isfinite(d["hi"])
            px, lo, hi = px[ok], Y(d["lo"][ok]), Y(d["hi"][ok])
            if len(px) < 2:
                return ""
            xs = np.concatenate([px, px[::-1]])
            ys = np.concatenate([hi, lo[::-1]])
            return (f'<path d="{path_d(xs, ys)}Z" fill="{d["color"]}" fill-opacity="{d["opacity"]}" '
                    f'stroke="none"/>')
        if op.kind == "hspan":
            y0, y1 = float(Y(d["y1"])), float(Y(d["y0"]))
            return (f'<rect x="{num(left)}" y="{num(y0)}" width="{num(pw)}" height="{num(y1 - y0)}" '
                    f'fill="{d["color"]}" fill-opacity="{d["opacity"]}"/>')
        if op.kind == "hline":
            py = num(float(Y(d["y"])))
            return (f'<line x1="{num(left)}" y1="{py}" x2="{num(left + pw)}" y2="{py}" '
                    f'stroke="{d["color"]}" stroke-width="{d["width"]}"{dash}/>')
        if op.kind == "vline":
            px = num(float(X(d["x"])))
            return (f'<line x1="{px}" y1="{num(top)}" x2="{px}" y2="{num(top + ph)}" '
                    f'stroke="{d["color"]}" stroke-width="{d["width"]}"{dash}/>')
        if op.kind == "segments":
            parts = []
            for x0, y0, x1, y1 in d["segs"]:
                parts.append(f"M{num(float(X(x0)))},{num(float(Y(y0)))} "
                             f"{num(float(X(x1)))},{num(float(Y(y1)))}")
            if not parts:
                return ""
            opa = f' stroke-opacity="{d["opacity"]}"' if d["opacity"] != 1 else ""
            return (f'<path d="{"".join(parts)}" fill="none" stroke="{d["color"]}" '
                    f'stroke-width="{d["width"]}" stroke-linecap="round"{dash}{opa}/>')
        if op.kind == "circle":
            r = abs(float(X(d["cx"] + d["r"]) - X(d["cx"])))
            return (f'<circle cx="{num(float(X(d["cx"])))}" cy="{num(float(Y(d["cy"])))}" '
                    f'r="{num(max(r, 5.0))}" fill="{d["color"]}" fill-opacity="0.12" '
                    f'stroke="{d["color"]}"{dash}/>')
        if op.kind == "markers":
            return _markers(X(d["x"]), Y(d["y"]), d)
        if op.kind == "labels":
            out = []
            for px, py, txt in zip(X(d["x"]).tolist(), Y(d["y"]).tolist(), d["texts"]):
                if math.isfinite(px) and math.isfinite(py):
                    out.append(f'<text x="{num(px + d["dx"])}" y="{num(py + d["dy"])}" font-size="{FONT}" '
                               f'font-weight="600" fill="{d["color"]}">{text_markup(str(txt))}</text>')
            return "".join(out)
        raise ValueError(op.kind)


def _markers(px, py, d) -> str:
    out = []
    fill = d["color"] if d["filled"] else "#fff"
    s = d["size"]
    for k, (x, y) in enumerate(zip(np.asarray(px).tolist(), np.asarray(py).tolist())):
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        if d["shape"] == "triangle":
            a = 0.0 if d["angle"] is None else float(d["angle"][k % len(d["angle"])])
            # heading a (radians, math convention); screen y grows downwards
            pts = []
            for da, rr in ((0.0, 1.6 * s), (2.5, s), (-2.5, s)):
                pts.append(f"{num(x + rr * math.cos(a + da))},{num(y - rr * math.sin(a + da))}")
            out.append(f'<polygon points="{" ".join(pts)}" fill="{fill}" stroke="{d["color"]}" '
                       f'stroke-width="1"/>')
        elif d["shape"] == "square":
            out.append(f'<rect x="{num(x - s)}" y="{num(y - s)}" width="{num(2 * s)}" '
                       f'height="{num(2 * s)}" fill="{fill}" stroke="{d["color"]}"/>')
        else:
            out.append(f'<circle cx="{num(x)}" cy="{num(y)}" r="{num(s)}" fill="{fill}" '
                       f'stroke="{d["color"]}" stroke-width="1.2"/>')
    return "".join(out)


def _legend_symbol(spec: dict, x: float, y: float) -> str:
    kind = spec.get("kind", "line")
    c = spec.get("color", INK)
    if kind == "box":
        return (f'<rect x="{num(x)}" y="{num(y - 5)}" width="18" height="10" fill="{c}" '
                f'fill-opacity="{max(spec.get("opacity", 0.2), 0.25)}" stroke="none"/>')
    if kind == "marker":
        d = dict(color=c, shape=spec.get("shape", "circle"), size=4.0,
                 filled=spec.get("filled", True), angle=None)
        return _markers([x + 9], [y], d)
    if kind == "ring":
        return (f'<circle cx="{num(x + 9)}" cy="{num(y)}" r="5" fill="{c}" fill-opacity="0.12" stroke="{c}" '
                'stroke-dasharray="3 2"/>')
    dash = f' stroke-dasharray="{spec["dash"]}"' if spec.get("dash") else ""
    return (f'<line x1="{num(x)}" y1="{num(y)}" x2="{num(x + 18)}" y2="{num(y)}" stroke="{c}" '
            f'stroke-width="{spec.get("width", 1.5)}"{dash}/>')
