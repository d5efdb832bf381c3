"""Deployment over Zenoh (``stlagc agent``, ``stlagc plant``, ``stlagc launch``): every agent's
controller in its own process, the plant in another, talking over the ``eclipse-zenoh``
middleware (the optional extra ``stlagc[deploy]``).

``wire`` is the message format (numpy only); ``bus`` opens Zenoh sessions; ``slice`` is one
agent's part of the compiled controller; ``agent``, ``plant`` and ``launch`` are the commands;
``emit_agent`` writes one agent's controller as a standalone program (``stlagc compile
--emit-agent``).
The semantics are the sampled-data loop's (:mod:`stlagc_cli.simulation.sampled`): in lockstep a
deployed run reproduces ``stlagc simulate`` of the same scenario.
"""
