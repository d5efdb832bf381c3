"""The report's view of its inputs: ``check`` (+ optional ``verdict`` and trajectory),
its agents as columns (:mod:`.agents`: from the lists of a listed ``check.json``, or
from ``agents.parquet`` above ``CHECK_AGENTS_LISTED`` agents), with the focus agents and the
rows of the tables chosen.

Agent ids are opaque integers (the shipped scenarios number agents from 1 as the paper
does); :meth:`ReportData.cluster` is the index into the clusters (0-based), and the page
shows cluster ``k`` as ``I_{k+1}``, numbered from 1 as ``stlagc check`` prints them.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..diagnostics import UsageError, error
from ..limits import LIMITS, Limits
from .agents import AgentColumns, FamilyFacts, as_float, from_lists, from_table, lookup_rows

DEFAULT_WORST = 4     # plotted by default: this many worst by robustness, and as many by funnel margin
ALL_PLOTTED_MAX = 12  # up to this many agents, every agent is plotted
# Above this many agents the agents and funnel tables list a selection (:meth:`ReportData.table_rows`):
# 20,000 rows of the two tables are ~2.5 MB of a rooms page (benchmarks/bench_report.py --table: 2.6 MB
# at 10^6 agents), so the page of any N stays well under the 10 MB of issue 11 and renders in < 1 s.
TABLE_ROWS_MAX = LIMITS.table_rows_max


class FocusError(UsageError, ValueError):
    """A focus id that is not an agent of the scenario (a usage error, exit 2)."""
HEADING = re.compile(r"^(theta|psi|yaw|heading|orientation)(\[\d+\])?$", re.IGNORECASE)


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
    cols: AgentColumns
    listed: bool = True                 # check.json lists its agents (else: agents.parquet)
    edges: dict[str, np.ndarray] = field(default_factory=dict)
    graphs_listed: bool = True          # check.json lists the edges of the three agent graphs
    focus: list[int] = field(default_factory=list)
    user_focus: list[int] = field(default_factory=list)
    why: dict[int, str] = field(default_factory=dict)  # agent id -> why it is plotted
    traj_ids: np.ndarray | None = field(default=None, repr=False)    # the store's agents, by column
    traj_order: np.ndarray | None = field(default=None, repr=False)  # argsort of traj_ids
    table_rows_max: int = TABLE_ROWS_MAX  # the tables list every agent up to this many (Limits)

    # ---- construction ----------------------------------------------------
    @classmethod
    def build(cls, check: dict, verdict: dict | None, traj: Mapping[str, np.ndarray] | None,
              focus: Sequence[int] = (), agent_table: Mapping[str, object] | None = None,
              limits: Limits = LIMITS) -> ReportData:
        """The view of a run. ``agent_table`` (the columns of ``agents.parquet``) is needed, and
        used, only when ``check["agents"]`` is null (a check document above its listing limit);
        ``limits.table_rows_max`` caps the tables' rows."""
        if not isinstance(check, Mapping):
            raise TypeError("check must be the dict of `stlagc check --json`")
        listed = check.get("agents") is not None or agent_table is None
        if check.get("agents") is None and agent_table is not None:  # i.e. not listed
            cols = from_table(check, agent_table)
        elif check.get("agents") is None and int((check.get("summary") or {}).get("agents") or 0) > 0:
            raise ValueError("check.json lists no agents: pass agent_table, the columns of agents.parquet")
        else:
            cols = from_lists(check, verdict)
        graphs = check.get("graphs") or {}
        m = cls(dict(check), verdict, traj, cols, listed, table_rows_max=limits.table_rows_max)
        m.graphs_listed = all(graphs.get(k) is not None for k in ("task", "communication", "coupling")) or listed
        m.edges = {k: edge_array(graphs.get(k)) for k in ("task", "communication", "coupling")}
        m.edges["cluster"] = edge_array((check.get("cluster_graph") or {}).get("edges"))
        if traj is not None and "agent_ids" in traj:
            tids = np.asarray(traj["agent_ids"], dtype=np.int64)
            m.traj_ids, m.traj_order = tids, np.argsort(tids, kind="stable")
        m.user_focus = []
        rows = cols.rows_of(list(focus)) if len(focus) else np.zeros(0, np.int64)
        for i, row in zip((int(i) for i in focus), rows.tolist()):
            if row < 0:
                known = ", ".join(str(a) for a in cols.ids[:8].tolist())
                raise FocusError(error("unknown-agent", f"focus agent {i} is not an agent of the scenario",
                                       hint=f"agent ids: {known}{', ...' if cols.n > 8 else ''}"))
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
        by_rob = "smallest robustness" if self.has_verdict else "first agents"
        for reason, ids in ((by_rob, self.worst(DEFAULT_WORST)),
                            ("smallest funnel margin", self.worst(DEFAULT_WORST, "funnel_margin"))):
            for i in ids:
                if i not in self.why:
                    chosen.append(i)
                    self.why[i] = reason
        if self.n_agents <= ALL_PLOTTED_MAX:
            for i in self.cols.ids.tolist():
                if i not in self.why:
                    chosen.append(i)
                    self.why[i] = "every agent"
        return chosen

    def _worst_rows(self, k: int, key: str, exclude: np.ndarray | None = None) -> np.ndarray:
        """Rows of the ``k`` smallest finite ``key`` of the verdict (ties: smaller id first)."""
        val = self.cols.robustness if key == "robustness" else self.cols.funnel_margin
        ok = np.isfinite(val) & self.cols.in_verdict
        if exclude is not None:
            ok &= ~exclude
        rows = np.flatnonzero(ok)
        if k < len(rows):  # a partial sort first: 10^6 agents, a few thousand asked
            part = np.argpartition(val[rows], k)[:k + 1]
            cut = val[rows][part].max()
            rows = rows[val[rows] <= cut]
        return rows[np.lexsort((self.cols.ids[rows], val[rows]))[:k]]

    def worst(self, k: int, key: str = "robustness") -> list[int]:
        """The ``k`` agents with the smallest ``key`` of the verdict (``robustness`` or
        ``funnel_margin``; agents without a finite value never), else the first ``k``."""
        if self.has_verdict:
            return self.cols.ids[self._worst_rows(k, key)].tolist()
        return self.cols.ids[:k].tolist() if key == "robustness" else []

    def min_margin_agent(self) -> int | None:
        worst = self.worst(1, "funnel_margin") if self.has_verdict else []
        return worst[0] if worst else None

    def table_rows(self) -> np.ndarray:
        """The rows the agents and funnel tables list, in row order: every agent up to
        ``table_rows_max`` (:data:`TABLE_ROWS_MAX`); above, the violated (and unverified) tasks, the plotted agents,
        then the agents of smallest robustness and, for the last quarter, of smallest funnel
        margin (without a verdict: the plotted agents and the first agents)."""
        n, cap = self.n_agents, self.table_rows_max
        if n <= cap:
            return np.arange(n)
        c = self.cols
        take = np.zeros(n, bool)
        if self.has_verdict:
            bad = np.flatnonzero(c.in_verdict & (c.satisfied != 1))
            take[bad[np.lexsort((c.ids[bad], np.nan_to_num(c.robustness[bad], nan=-np.inf)))][:cap]] = True
        focus_rows = c.rows_of(self.focus) if self.focus else np.zeros(0, np.int64)
        take[focus_rows[focus_rows >= 0]] = True
        if self.has_verdict:
            left = cap - int(take.sum())
            if left > 0:
                take[self._worst_rows(left - left // 4, "robustness", exclude=take)] = True
            left = cap - int(take.sum())
            if left > 0:
                take[self._worst_rows(left, "funnel_margin", exclude=take)] = True
        rows = np.flatnonzero(take)
        if len(rows) < cap:  # no verdict, or too few finite values: the first agents fill the table
            rows = np.union1d(rows, np.flatnonzero(~take)[:cap - len(rows)])
        return rows

    # ---- per-agent access ------------------------------------------------------
    @property
    def n_agents(self) -> int:
        return self.cols.n

    @property
    def has_verdict(self) -> bool:
        """The verdict has per-agent results (``verdict.json`` lists agents, or agents.parquet)."""
        return self.cols.has_verdict

    @property
    def has_funnels(self) -> bool:
        return bool(self.cols.active.any())

    def has_agent(self, aid: int) -> bool:
        return self.cols.row_of(aid) is not None

    def _row(self, aid: int) -> int:
        """The agent's row in ``cols``; for an agent of the run (callers ask :meth:`has_agent`)."""
        r = self.cols.row_of(aid)
        if r is None:
            raise KeyError(f"agent {aid} is not an agent of this run")
        return r

    @property
    def _trajectory(self) -> Mapping[str, np.ndarray]:
        """``traj``, for the methods that read it (callers ask :attr:`has_traj` first)."""
        if self.traj is None:
            raise ValueError("this run has no trajectory store")
        return self.traj

    def family(self, aid: int) -> str:
        return self.cols.family[self._row(aid)]

    def cluster(self, aid: int) -> int | None:
        """The 0-based cluster index of the agent, or None."""
        r = self.cols.row_of(aid)
        k = -1 if r is None else int(self.cols.cluster[r])
        return None if k < 0 else k

    def verdict_of(self, aid: int) -> dict | None:
        r = self.cols.row_of(aid)
        return None if r is None else self.cols.verdict_record(r)

    def funnel_of(self, aid: int) -> dict | None:
        r = self.cols.row_of(aid)
        return None if r is None else self.cols.funnel_record(r)

    @property
    def has_traj(self) -> bool:
        return self.traj is not None and "t" in self.traj

    def t(self) -> np.ndarray:
        return np.asarray(self._trajectory["t"], dtype=float)

    def horizon(self) -> float:
        if self.has_traj and len(self._trajectory["t"]):
            return float(np.asarray(self._trajectory["t"])[-1])
        if self.verdict and (self.verdict.get("summary") or {}).get("horizon"):
            return as_float(self.verdict["summary"]["horizon"])
        c = self.cols
        iv = c.intervals.get("t_star")
        parts = [c.params["t_star"][c.active]] if "t_star" in c.params else []
        if iv is not None:
            parts.append(iv.hi[c.active & iv.present])
        ts = np.concatenate(parts) if parts else np.zeros(0)
        ts = ts[np.isfinite(ts) & (ts > 0)]
        return 1.25 * float(ts.max()) if len(ts) else 10.0

    def state_columns(self, aid: int) -> list[tuple[str, int]]:
        r = self._row(aid)
        lo = int(self.cols.slice_start[r])
        return [(name, lo + k) for k, name in enumerate(self.cols.facts(r).state)]

    def position_columns(self, aid: int) -> tuple[int, int] | None:
        r = self._row(aid)
        facts = self.cols.facts(r)
        if not facts.planar:
            return None
        if facts.position is not None:
            lo = int(self.cols.slice_start[r])
            return lo + facts.position[0], lo + facts.position[1]
        cols = self.state_columns(aid)
        return (cols[0][1], cols[1][1]) if len(cols) >= 2 else None

    def planar_ids(self) -> np.ndarray:
        """The ids of the agents whose family is planar (their positions can be plotted)."""
        c = self.cols
        planar = [k for k, v in enumerate(c.family.values) if c.families.get(v) is not None
                  and c.families[v].planar and (c.families[v].position is not None or len(c.families[v].state) >= 2)]
        return c.ids[np.isin(c.family.codes, planar)]

    def planar_count(self) -> int:
        """How many agents belong to a planar family (``planar`` in check.json)."""
        c = self.cols
        planar = [k for k, v in enumerate(c.family.values) if c.families.get(v, FamilyFacts()).planar]
        return int(np.isin(c.family.codes, planar).sum())

    def heading_column(self, aid: int) -> int | None:
        for name, col in self.state_columns(aid):
            if HEADING.match(name):
                return col
        return None

    def x_cols(self, cols: Sequence[int]) -> np.ndarray:
        x = self._trajectory["x"]
        return np.asarray(x[:, list(cols)], dtype=float)

    def _traj_col(self, aid: int) -> int | None:
        """The agent's column in the trajectory's per-agent arrays, None when not saved."""
        if not self.has_traj or self.traj_ids is None or self.traj_order is None:  # build sets both ids and order
            return None
        k = int(lookup_rows(self.traj_ids, self.traj_order, [aid])[0])
        return None if k < 0 else k

    def not_saved(self, aid: int) -> bool:
        """The store lists its agents and not this one (``--save`` kept other agents only)."""
        return self.traj_ids is not None and self._traj_col(aid) is None

    def u_cols(self, aid: int) -> tuple[list[int], np.ndarray] | None:
        col = self._traj_col(aid)
        if col is None or "u" not in self._trajectory:  # a column: has_traj
            return None
        us = self._trajectory.get("u_slices")
        if us is None:
            return None
        lo, hi = (int(v) for v in np.asarray(us)[col])
        if hi <= lo:
            return None
        cols = list(range(lo, hi))
        return cols, np.asarray(self._trajectory["u"][:, lo:hi], dtype=float)

    def series(self, key: str, aid: int) -> np.ndarray | None:
        col = self._traj_col(aid)
        if not self.has_traj or key not in self._trajectory or col is None:
            return None
        return np.asarray(self._trajectory[key][:, col], dtype=float)

    # ---- summaries ---------------------------------------------------------------
    def task_text(self, aid: int) -> str:
        """The agent's task instantiated for it (``x[4] - x[3]``), else the rule as written."""
        r = self.cols.row_of(aid)
        if r is None:
            return ""
        inst = self.cols.task_instance
        return inst[r] if inst is not None else self.cols.task[r]

    def rule_text(self, aid: int) -> str:
        """The task rule as written in the scenario (``x[i] - x[i-1]``)."""
        r = self.cols.row_of(aid)
        return "" if r is None else self.cols.task[r]

    def relaxed_ids(self) -> np.ndarray:
        return self.cols.ids[self.cols.active & self.cols.relaxed]

    def violated_ids(self) -> np.ndarray:
        """Agents whose task the verdict does not count as satisfied (violated or unverified)."""
        return self.cols.ids[self.cols.in_verdict & (self.cols.satisfied != 1)]

    def left_funnel_ids(self) -> np.ndarray:
        return self.cols.ids[self.cols.in_verdict & np.isfinite(self.cols.left_funnel_at)]

    def n_clusters(self) -> int:
        if self.check.get("clusters") is not None:
            return len(self.check["clusters"])
        return int((self.check.get("cluster_sizes") or {}).get("count") or 0)

    def cluster_members(self) -> list:
        """The members of each cluster: ``check["clusters"]`` when listed, else from the cluster column."""
        if self.check.get("clusters") is not None:
            return list(self.check["clusters"])
        return self.cols.cluster_members()

    def edge_count(self, kind: str) -> int:
        if self.graphs_listed:
            return len(self.edges[kind])
        return int((self.check.get("graph_sizes") or {}).get(kind) or 0)

    def warning_diagnostics(self) -> list[dict]:
        return [d for d in self.check.get("diagnostics") or []
                if str(d.get("severity", "")).lower() in ("warning", "error")]
