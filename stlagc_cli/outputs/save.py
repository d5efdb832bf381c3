"""What ``--save`` keeps in full in ``trajectory.zarr``: which arrays, for which agents.

    --save ARRAYS[@AGENTS]

``ARRAYS`` is ``all``, ``none`` or a comma list of ``x``, ``u``, ``rho`` (``rho_psi`` and
``rho_smooth``) and ``funnel`` (``funnel_lower`` and ``funnel_upper``); ``AGENTS`` is
``all``, ``focus`` (the scenario's ``report.focus``), ``worst:K`` (the K agents of smallest
robustness), an id range ``I..J`` or a single id, joined with ``+``
(``focus+worst:100+1..10``). The default, ``all@auto``, keeps every agent up to
:data:`FULL_AGENTS` agents and ``focus+worst:1000`` beyond, so that a run of 10^6 agents
stays far below 2 GB on disk; ``t`` is always kept.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np

from .store import ARRAY_GROUPS

FULL_AGENTS = 10_000
LARGE_DEFAULT = "focus+worst:1000"
_ITEM = re.compile(r"^(?:all|auto|focus|worst:\d+|-?\d+(?:\.\.-?\d+)?)$")


@dataclasses.dataclass(frozen=True)
class SaveSpec:
    """A parsed ``--save`` value: array groups (keys of ``ARRAY_GROUPS``) and agent items."""

    arrays: tuple[str, ...] = tuple(ARRAY_GROUPS)
    agents: tuple[str, ...] = ("auto",)

    @property
    def text(self) -> str:
        return (",".join(self.arrays) or "none") + "@" + "+".join(self.agents)


def parse_save(text: str | None) -> SaveSpec:
    """Parse a ``--save`` value; a malformed one raises ``ValueError`` with what is wrong."""
    if text is None or not text.strip():
        return SaveSpec()
    arrays_text, _, agents_text = text.strip().partition("@")
    names = [s.strip() for s in arrays_text.split(",") if s.strip()]
    if names == ["all"]:
        arrays = tuple(ARRAY_GROUPS)
    elif names == ["none"]:
        arrays = ()
    else:
        unknown = [n for n in names if n not in ARRAY_GROUPS]
        if unknown or not names:
            raise ValueError(f"unknown array {unknown[0] if unknown else '(none given)'!r} in --save {text!r}; "
                             f"choose from all, none, {', '.join(ARRAY_GROUPS)}")
        arrays = tuple(n for n in ARRAY_GROUPS if n in names)
    items = tuple(s.strip() for s in (agents_text or "auto").split("+"))
    bad = [s for s in items if not _ITEM.match(s)]
    if bad:
        raise ValueError(f"cannot read the agents {bad[0]!r} of --save {text!r}; write all, focus, worst:K, "
                         f"an id I or a range I..J, joined with +")
    return SaveSpec(arrays, items)


def keeps_every_agent(spec: SaveSpec, n_agents: int) -> bool:
    """Whether ``spec`` keeps all ``n_agents`` agents in full (known before the run: no
    ``worst:K`` needs the verdict)."""
    return "all" in spec.agents or ("auto" in spec.agents and n_agents <= FULL_AGENTS)


def select_agents(spec: SaveSpec, ids: np.ndarray, robustness: np.ndarray, focus: list[int]) -> np.ndarray:
    """The saved agents' indices (sorted, ``(S,)`` int) for a run of agents ``ids`` ``(A,)``.

    ``robustness`` ``(A,)`` orders ``worst:K`` (NaN, unverified, counts as worst).
    """
    A = len(ids)
    items = list(spec.agents)
    if "auto" in items:
        items.remove("auto")
        items += ["all"] if A <= FULL_AGENTS else LARGE_DEFAULT.split("+")
    keep = np.zeros(A, bool)
    for item in items:
        if item == "all":
            keep[:] = True
        elif item == "focus":
            keep |= np.isin(ids, np.asarray(focus, dtype=ids.dtype))
        elif item.startswith("worst:"):
            k = min(int(item[6:]), A)
            if k:
                order = np.argsort(np.where(np.isnan(robustness), -np.inf, robustness), kind="stable")
                keep[order[:k]] = True
        else:
            lo, _, hi = item.partition("..")
            keep |= (ids >= int(lo)) & (ids <= int(hi or lo))
    return np.flatnonzero(keep)


def saved_columns(slices: np.ndarray, agents: np.ndarray) -> np.ndarray:
    """The layout columns of ``agents``: ``(C,)`` int in layout order.

    Parameters
    ----------
    slices : (A, 2) each agent's columns ``[start, stop)`` in the full layout
    agents : (S,) saved agent indices, sorted
    """
    sel = slices[agents]
    widths = sel[:, 1] - sel[:, 0]
    if not len(agents) or not widths.sum():
        return np.zeros(0, np.int64)
    stops = np.cumsum(widths)
    # Vectorised concatenation of the ranges [start, stop) of every saved agent.
    return (np.repeat(sel[:, 0] - (stops - widths), widths) + np.arange(int(stops[-1]))).astype(np.int64)
