"""State and input layout of all agents, and resolution of agent ids.

Agents come in families (``rooms 1..N``) or as single agents (a family of one). Ids
are global integers; each family owns a contiguous id range. The global state vector
``x`` stacks families in declaration order and, inside a family, members in id order,
so a family's states are one contiguous block ``x[x_offset : x_offset + M*n]`` that
reshapes to ``(M, n)``: every family-wide numpy operation is a view, never a gather.
"""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Component:
    name: str
    size: int
    offset: int  # within one agent's state


@dataclasses.dataclass(frozen=True)
class FamilyLayout:
    name: str
    first_id: int
    count: int
    ring: bool
    components: tuple[Component, ...]
    n_state: int
    n_input: int
    x_offset: int
    u_offset: int
    agent_offset: int  # global agent index of the first member
    position: str | None = None
    heading: str | None = None

    @property
    def ids(self) -> np.ndarray:
        return np.arange(self.first_id, self.first_id + self.count, dtype=np.int64)

    @property
    def last_id(self) -> int:
        return self.first_id + self.count - 1

    def component(self, name: str) -> Component | None:
        return next((c for c in self.components if c.name == name), None)

    def columns(self, name: str, positions: np.ndarray) -> np.ndarray:
        """Global state columns of component ``name`` for members at ``positions``: ``(M, size)``."""
        comp = self.component(name)
        assert comp is not None
        base = self.x_offset + np.asarray(positions, dtype=np.int64) * self.n_state + comp.offset
        return base[:, None] + np.arange(comp.size, dtype=np.int64)[None, :]

    def wrap(self, ids: np.ndarray) -> np.ndarray:
        """Ring families wrap ids around their range (room 0 is room N, room N+1 is room 1)."""
        if not self.ring:
            return ids
        return (ids - self.first_id) % self.count + self.first_id

    def state_names(self) -> list[str]:
        out: list[str] = []
        for c in self.components:
            out.extend([c.name] if c.size == 1 else [f"{c.name}[{k}]" for k in range(c.size)])
        return out


@dataclasses.dataclass(frozen=True)
class Layout:
    families: tuple[FamilyLayout, ...]
    n_state: int
    n_input: int
    n_agents: int

    def family(self, name: str) -> FamilyLayout:
        return next(f for f in self.families if f.name == name)

    def families_with(self, component: str) -> list[FamilyLayout]:
        return [f for f in self.families if f.component(component) is not None]

    def agent_ids(self) -> np.ndarray:
        return np.concatenate([f.ids for f in self.families]) if self.families else np.zeros(0, np.int64)

    def agent_index(self, ids: np.ndarray) -> np.ndarray:
        """Global agent index of each id, or -1 for ids no family owns."""
        ids = np.asarray(ids, dtype=np.int64)
        out = np.full(ids.shape, -1, dtype=np.int64)
        for f in self.families:
            inside = (ids >= f.first_id) & (ids <= f.last_id)
            out[inside] = f.agent_offset + (ids[inside] - f.first_id)
        return out

    def column_agents(self) -> np.ndarray:
        """For every state column, the global index of the agent that owns it: ``(n,)``."""
        return np.concatenate([np.repeat(np.arange(f.agent_offset, f.agent_offset + f.count), f.n_state)
                               for f in self.families])

    def agent_slices(self) -> np.ndarray:
        """``(A, 2)`` start/stop of every agent's state columns."""
        return self._slices("x_offset", "n_state")

    def input_slices(self) -> np.ndarray:
        """``(A, 2)`` start/stop of every agent's input columns."""
        return self._slices("u_offset", "n_input")

    def _slices(self, offset: str, width: str) -> np.ndarray:
        out = []
        for f in self.families:
            w = getattr(f, width)
            starts = getattr(f, offset) + np.arange(f.count, dtype=np.int64) * w
            out.append(np.stack([starts, starts + w], axis=1))
        return np.concatenate(out)

    def agent_family(self, agent: int) -> FamilyLayout:
        for f in self.families:
            if f.agent_offset <= agent < f.agent_offset + f.count:
                return f
        raise IndexError(agent)


def input_norms(layout: Layout, u: np.ndarray) -> np.ndarray:
    """Per agent the Euclidean norm of its input block, ``(A,)`` (0 for an agent without input);
    ``u`` is ``(m,)`` or samples ``(K, m)`` (then ``(K, A)``), laid out as ``layout``."""
    out = np.zeros(u.shape[:-1] + (layout.n_agents,))
    for fam in layout.families:
        if fam.n_input == 0:
            continue
        block = u[..., fam.u_offset:fam.u_offset + fam.count * fam.n_input]
        block = block.reshape(u.shape[:-1] + (fam.count, fam.n_input))
        out[..., fam.agent_offset:fam.agent_offset + fam.count] = np.sqrt(np.sum(block * block, axis=-1))
    return out
