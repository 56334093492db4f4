"""A law whose torque has the wrong shape (tests/python_laws.rs,
`a_law_that_returns_the_wrong_shape_is_switched_off`).

It drives like examples/laws/pd_consensus.py until t = 1 s, then returns a tau of three numbers
(a torque is two: drive, steering): the launcher must fail the law with a message naming `tau`
and this file's line, switch its car off, and end the run with exit status 3 and a whole log.
"""
import importlib.util
import os

import fleet

_here = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "pd_consensus", os.path.join(_here, "..", "..", "examples", "laws", "pd_consensus.py")
)
_pd = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_pd)


class WrongShape(_pd.PdConsensus):
    def step(self, inp):
        out = super().step(inp)
        if inp.t >= 1.0:
            return fleet.Output((out.tau[0], out.tau[1], 0.0), out.reference)
        return out
