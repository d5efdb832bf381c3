"""The funnel policy that needs the closed loop: the inputs at t = 0+ of eq. ``controller`` and
the bounded policy built on them (``options.funnel.policy``).

It sits above ``analysis`` (the synthesis of each funnel, one equation per function) and
``simulation`` (the controller it evaluates at ``x0``), so neither of those imports the other
through it; ``pipeline`` calls it as its synthesis stage.
"""
