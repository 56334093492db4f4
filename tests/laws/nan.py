"""A law whose torque is not a number (tests/python_laws.rs, `a_law_that_returns_nan_is_switched_off`).

It drives like examples/laws/pd_consensus.py until t = 1 s, then returns tau[0] = NaN (the
steering torque stays a number): the launcher must fail the law ("non-finite", "tau[0] = NaN",
t = 1.000 s), switch its car off, and end the run with exit status 3 and a whole log.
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


class Nan(_pd.PdConsensus):
    def step(self, inp):
        out = super().step(inp)
        if inp.t >= 1.0:
            return fleet.Output((float("nan"), out.tau[1]), out.reference, diag=out.diag)
        return out
