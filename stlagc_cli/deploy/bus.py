"""Zenoh sessions of a deployment: peer mode on explicit endpoints, multicast scouting off.

A session is opened with the endpoints it listens on and connects to (``tcp/HOST:PORT``;
``stlagc launch`` picks free ports on 127.0.0.1). Multicast scouting stays off, so two
deployments on one network never find each other by accident; a real network or a Zenoh
router is reached with ``--connect``/``--listen``.
"""

from __future__ import annotations

import json
import queue
import socket

from ..diagnostics import StlagcError, error

#: The hint of a missing ``eclipse-zenoh``.
INSTALL_HINT = "pip install 'stlagc[deploy]' (the eclipse-zenoh package)"


def deploy_error(message: str, hint: str | None = None) -> StlagcError:
    """The one error of a deployment that cannot run (code ``deploy-failed``)."""
    return StlagcError(error("deploy-failed", message, hint=hint))


def zenoh_module():
    """The ``zenoh`` module, or a ``deploy-failed`` error naming the extra to install."""
    try:
        import zenoh
    except ImportError:
        raise deploy_error("deployment needs the Zenoh middleware, which is not installed", INSTALL_HINT) from None
    return zenoh


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now (the kernel's pick)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def open_session(listen=(), connect=()):
    """A Zenoh peer session listening on ``listen`` and connecting to ``connect`` (lists of
    endpoints such as ``tcp/127.0.0.1:7447``), multicast scouting off."""
    zenoh = zenoh_module()
    if not listen and not connect:
        raise deploy_error("a deployment's process needs an endpoint: no --listen and no --connect given",
                           "the plant: --listen tcp/0.0.0.0:7447; an agent: --connect tcp/PLANT-HOST:7447")
    for endpoint in (*listen, *connect):
        if "/" not in endpoint:
            raise deploy_error(f"'{endpoint}' is not a Zenoh endpoint",
                               "write PROTOCOL/ADDRESS, e.g. tcp/127.0.0.1:7447")
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", json.dumps(list(listen)))
    config.insert_json5("connect/endpoints", json.dumps(list(connect)))
    try:
        return zenoh.open(config)
    except zenoh.ZError as exc:
        raise deploy_error(f"cannot open a Zenoh session on {', '.join((*listen, *connect))}: "
                           f"{str(exc).split(' at ')[0]}", "check the endpoints (e.g. tcp/127.0.0.1:7447) and "
                           "that the port is free") from None


class Inbox(queue.Queue):
    """A queue that keeps its Zenoh subscribers alive as long as it lives."""

    subscribers: list


def inbox(session, keys) -> Inbox:
    """A queue receiving ``(key, payload bytes)`` of every sample on each key expression of
    ``keys`` (the subscribers are kept on the queue so they live as long as it)."""
    q = Inbox()
    q.subscribers = [session.declare_subscriber(k, lambda s: q.put((str(s.key_expr), s.payload.to_bytes())))
                     for k in keys]
    return q
