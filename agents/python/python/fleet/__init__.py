"""Write a vehicle's control law of the fleet as a Python class.

A law is a plain class::

    class MyLaw:
        diagnostics = ("e_along", "e_cross")   # optional: names of Output.diag entries
        gains = {"kp": 1.0}                     # optional: defaults of the [control.gains] it reads
        def __init__(self, ctx): ...            # ctx: fleet.Context
        def step(self, inp): ...                # inp: fleet.Input -> fleet.Output (or a dict)
        def reset(self): ...

named in a scenario as ``control.law = "python:PATH:CLASS"`` (or a ``[[vehicle_law]]``), and run
by ``python -m fleet agent`` inside the fleet's own Rust agent loop. See docs/python-api.md.
"""

from ._fleet import (
    Broadcast,
    Context,
    Event,
    Input,
    Measured,
    Neighbour,
    Output,
    PathPoint,
    Vehicle,
    __version__,
)

__all__ = [
    "Input",
    "Measured",
    "Neighbour",
    "Broadcast",
    "Output",
    "Event",
    "Context",
    "Vehicle",
    "PathPoint",
    "__version__",
]
