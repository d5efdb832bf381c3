"""The report's view of its inputs: ``check`` (+ optional ``verdict`` and trajectory),
indexed by agent id, with the focus agents chosen.

Agent ids are opaque integers (the shipped scenarios number agents from 1 as the paper
does); ``cluster_of`` holds the index into ``check["clusters"]`` (0-based), and the page
shows cluster ``k`` as ``I_{k+1}``, numbered from 1 as ``stlagc check`` prints them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..diagnostics import UsageError, error

DEFAULT_WORST = 4     # plotted by default: this many worst by robustness, and as many by funnel margin
ALL_PLOTTED_MAX = 12  # up to this many agents, every agent is plotted


class FocusError(UsageError, ValueError):
    """A focus id that is not an agent of the scenario (a usage error, exit 2)."""
HEADING = re.compile(r"^(theta|psi|yaw|heading|orientation)(\[\d+\])?$", re.IGNORECASE)


def as_float(v) -> float:
    """A float from JSON: numbers, ``None`` (NaN) and the strings 'inf'/'-inf'/'nan'."""
    if v is None:
        return math.nan
    if isinstance(v, str):
        try:
            return float(v.replace("\u221e", "inf"))
        except ValueError:
            return math.nan
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def edge_array(pairs) -> np.ndarray:
    a = np.asarray(pairs if pairs is not None else [], dtype=np.int64)
    return a.reshape(-1, 2) if a.size else np.zeros((0, 2), dtype=np.int64)


def gamma(f: Mapping, t: np.ndarray) -> np.ndarray:
    g0, gi, l = as_float(f.get("gamma_0")), as_float(f.get("gamma_inf")), as_float(f.get("l"))
    return (g0 - gi) * np.exp(-l * np.asarray(t, float)) + gi


@dataclass
class ReportData:
    check: dict
    verdict: dict | None
    traj: Mapping[str, np.ndarray] | None
    agents: list[dict] = field(default_factory=list)
    by_id: dict[int, dict] = field(default_factory=dict)
    verdict_by_id: dict[int, dict] = field(default_factory=dict)
    funnel_by_id: dict[int, dict] = field(default_factory=dict)
    cluster_of: dict[int, int] = field(default_factory=dict)
    col_of: dict[int, int] = field(default_factory=dict)
    edges: dict[str, np.ndarray] = field(default_factory=dict)
    focus: list[int] = field(default_factory=list)
    user_focus: list[int] = field(default_factory=list)
    why: dict[int, str] = field(default_factory=dict)  # agent id -> why it is plotted

    # ---- construction ----------------------------------------------------
    @classmethod
    def build(cls, check: dict, verdict: dict | None, traj: Mapping[str, np.ndarray] | None,
              focus: Sequence[int] = ()) -> ReportData:
        if not isinstance(check, Mapping):
            raise TypeError("check must be the dict of `stlagc check --json`")
        m = cls(dict(check), verdict, traj)
        m.agents = list(check.get("agents") or [])
        m.by_id = {int(a["id"]): a for a in m.agents}
        for k, members in enumerate(check.get("clusters") or []):
            for i in members:
                m.cluster_of[int(i)] = k
        for a in m.agents:
            if "cluster" in a and a["cluster"] is not None:
                m.cluster_of.setdefault(int(a["id"]), int(a["cluster"]))
        m.funnel_by_id = {int(f["id"]): f for f in check.get("funnels") or []}
        if verdict:
            m.verdict_by_id = {int(a["id"]): a for a in verdict.get("agents") or []}
        if traj is not None and "agent_ids" in traj:
            m.col_of = {int(i): k for k, i in enumerate(np.asarray(traj["agent_ids"]).tolist())}
        graphs = check.get("graphs") or {}
        m.edges = {k: edge_array(graphs.get(k)) for k in ("task", "communication", "coupling")}
        m.edges["cluster"] = edge_array((check.get("cluster_graph") or {}).get("edges"))
        m.user_focus = []
        for i in focus:
            i = int(i)
            if i not in m.by_id:
                known = ", ".join(str(a) for a in list(m.by_id)[:8])
                raise FocusError(error("unknown-agent", f"focus agent {i} is not an agent of the scenario",
                                       hint=f"agent ids: {known}{', ...' if len(m.by_id) > 8 else ''}"))
            if i not in m.user_focus:
                m.user_focus.append(i)
        m.focus = m._choose_focus()
        return m

    def _choose_focus(self) -> list[int]:
        """The agents plotted: the user's focus, then the ``DEFAULT_WORST`` worst by robustness
        and the ``DEFAULT_WORST`` worst by funnel margin (so the agent of either summary
        minimum always has plots), and, up to ``ALL_PLOTTED_MAX`` agents, every other one.
        ``why`` records each card's reason."""
        chosen = list(self.user_focus)
        self.why = {i: "focus" for i in chosen}
        by_rob = "smallest robustness" if self.verdict_by_id else "first agents"
        for reason, ids in ((by_rob, self.worst(DEFAULT_WORST)),
                            ("smallest funnel margin", self.worst(DEFAULT_WORST, "funnel_margin"))):
            for i in ids:
                if i not in self.why:
                    chosen.append(i)
                    self.why[i] = reason
        if self.n_agents <= ALL_PLOTTED_MAX:
            for a in self.agents:
                i = int(a["id"])
                if i not in self.why:
                    chosen.append(i)
                    self.why[i] = "every agent"
        return chosen

    def worst(self, k: int, key: str = "robustness") -> list[int]:
        """The ``k`` agents with the smallest ``key`` of the verdict (``robustness`` or
        ``funnel_margin``; agents without a finite value never), else the first ``k``."""
        if self.verdict_by_id:
            ids = np.fromiter(self.verdict_by_id.keys(), dtype=np.int64)
            val = np.array([as_float(a.get(key)) for a in self.verdict_by_id.values()])
            finite = np.isfinite(val)
            order = np.lexsort((ids[finite], val[finite]))[:k]
            return [int(i) for i in ids[finite][order] if int(i) in self.by_id]
        return [int(a["id"]) for a in self.agents[:k]] if key == "robustness" else []

    def min_margin_agent(self) -> int | None:
        worst = self.worst(1, "funnel_margin") if self.verdict_by_id else []
        return worst[0] if worst else None

    # ---- per-agent access ------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return len(self.agents)

    @property
    def has_traj(self) -> bool:
        return self.traj is not None and "t" in self.traj

    def t(self) -> np.ndarray:
        return np.asarray(self.traj["t"], dtype=float)

    def horizon(self) -> float:
        if self.has_traj and len(self.traj["t"]):
            return float(np.asarray(self.traj["t"])[-1])
        if self.verdict and (self.verdict.get("summary") or {}).get("horizon"):
            return as_float(self.verdict["summary"]["horizon"])
        ts = []
        for f in self.funnel_by_id.values():
            iv = (f.get("intervals") or {}).get("t_star")
            ts.append(as_float(f.get("t_star")))
            if iv:
                ts.append(as_float(iv[1]))
        ts = [v for v in ts if math.isfinite(v) and v > 0]
        return 1.25 * max(ts) if ts else 10.0

    def state_columns(self, aid: int) -> list[tuple[str, int]]:
        a = self.by_id[aid]
        lo = int((a.get("slice") or [0, 0])[0])
        return [(str(name), lo + k) for k, name in enumerate(a.get("state") or [])]

    def position_columns(self, aid: int) -> tuple[int, int] | None:
        a = self.by_id[aid]
        if not a.get("planar"):
            return None
        pos = a.get("position")
        if pos and len(pos) == 2:
            return int(pos[0]), int(pos[1])
        cols = self.state_columns(aid)
        return (cols[0][1], cols[1][1]) if len(cols) >= 2 else None

    def heading_column(self, aid: int) -> int | None:
        for name, col in self.state_columns(aid):
            if HEADING.match(name):
                return col
        return None

    def x_cols(self, cols: Sequence[int]) -> np.ndarray:
        x = self.traj["x"]
        return np.asarray(x[:, list(cols)], dtype=float)

    def u_cols(self, aid: int) -> tuple[list[int], np.ndarray] | None:
        if not self.has_traj or "u" not in self.traj or aid not in self.col_of:
            return None
        us = self.traj.get("u_slices")
        if us is None:
            return None
        lo, hi = (int(v) for v in np.asarray(us)[self.col_of[aid]])
        if hi <= lo:
            return None
        cols = list(range(lo, hi))
        return cols, np.asarray(self.traj["u"][:, lo:hi], dtype=float)

    def series(self, key: str, aid: int) -> np.ndarray | None:
        if not self.has_traj or key not in self.traj or aid not in self.col_of:
            return None
        return np.asarray(self.traj[key][:, self.col_of[aid]], dtype=float)

    # ---- summaries ---------------------------------------------------------------
    def task_text(self, aid: int) -> str:
        """The agent's task instantiated for it (``x[4] - x[3]``), else the rule as written."""
        a = self.by_id.get(aid) or {}
        return str(a.get("task_instance") or a.get("task") or "")

    def rule_text(self, aid: int) -> str:
        """The task rule as written in the scenario (``x[i] - x[i-1]``)."""
        return str((self.by_id.get(aid) or {}).get("task") or "")

    def relaxed_ids(self) -> list[int]:
        return [i for i, f in self.funnel_by_id.items() if f.get("relaxed")]

    def warning_diagnostics(self) -> list[dict]:
        return [d for d in self.check.get("diagnostics") or []
                if str(d.get("severity", "")).lower() in ("warning", "error")]
