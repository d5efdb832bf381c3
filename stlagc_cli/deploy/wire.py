"""The wire format of a deployment: key expressions and one versioned binary payload.

Keys (``<scenario>`` the scenario's name, ``<id>`` an agent id, or ``plant``)::

    stlagc/<scenario>/<id>/state    the plant -> agents: agent <id>'s measured state
    stlagc/<scenario>/<id>/input    agent <id> -> the plant: its input for one control instant
    stlagc/<scenario>/<id>/status   every process's heartbeat (values: STATUS_FIELDS)

Payload (little-endian), :data:`HEADER` then ``count`` float64 values in the layout's order
(a state: the agent's state components; an input: its input components)::

    offset  size  field
    0       4     magic b"STLG"
    4       2     format version (uint16, :data:`VERSION`)
    6       2     reserved, 0
    8       8     agent id (int64; -1 for the plant)
    16      8     time t [s, the scenario's clock] (float64)
    24      8     sequence number (uint64): the sender's control instant (state, input), a counter (status)
    32      4     count (uint32): the number of float64 values that follow
    36      4     reserved, 0
    40      8 count  values (float64)

Nothing here imports Zenoh: a robot's own code can read and write these bytes with numpy (or
``struct``) alone.
"""

from __future__ import annotations

import dataclasses
import struct

import numpy as np

MAGIC = b"STLG"
VERSION = 1
HEADER = struct.Struct("<4sHHqdQII")  # 40 bytes
PLANT_ID = -1

#: The values of a status message, in order.
STATUS_FIELDS = ("phase", "mode", "kill_request")
#: ``phase`` values.
READY, RUNNING, DONE = 1.0, 2.0, 3.0
#: ``mode`` values (the plant's status).
LOCKSTEP, REALTIME = 0.0, 1.0


class WireError(ValueError):
    """A payload that is not a message of this format and version."""


@dataclasses.dataclass(frozen=True)
class Message:
    """One decoded payload: ``values`` (count,) float64 in the layout's order."""

    agent: int
    t: float
    seq: int
    values: np.ndarray


def key(scenario: str, agent: int | str, kind: str) -> str:
    """``stlagc/<scenario>/<agent>/<kind>``, ``kind`` one of state, input, status."""
    if kind not in ("state", "input", "status"):
        raise ValueError(f"unknown key kind {kind!r}")
    name = "plant" if agent == PLANT_ID else str(agent)
    return f"stlagc/{scenario}/{name}/{kind}"


def encode(agent: int, t: float, seq: int, values) -> bytes:
    """The payload of one message: the header then ``values`` as float64."""
    v = np.ascontiguousarray(values, dtype="<f8").reshape(-1)
    return HEADER.pack(MAGIC, VERSION, 0, int(agent), float(t), int(seq), len(v), 0) + v.tobytes()


def decode(payload: bytes) -> Message:
    """The :class:`Message` of ``payload``; :class:`WireError` for another format or version."""
    if len(payload) < HEADER.size:
        raise WireError(f"a payload of {len(payload)} bytes is shorter than the {HEADER.size}-byte header")
    magic, version, _, agent, t, seq, count, _ = HEADER.unpack_from(payload)
    if magic != MAGIC:
        raise WireError(f"not an stlagc message (magic {magic!r}, expected {MAGIC!r})")
    if version != VERSION:
        raise WireError(f"wire format version {version}, this stlagc reads version {VERSION}")
    if len(payload) != HEADER.size + 8 * count:
        raise WireError(f"a payload of {len(payload)} bytes does not hold its {count} values")
    values = np.frombuffer(payload, dtype="<f8", count=count, offset=HEADER.size).astype(float)
    return Message(int(agent), float(t), int(seq), values)
