"""A law that names a field Output does not have (tests/python_laws.rs,
`a_law_that_names_an_unknown_field_is_switched_off`).

It drives like examples/laws/pd_consensus.py until t = 1 s, then builds its Output with
`speed=1.0`, a keyword Output does not take: the launcher must fail the law with a message naming
`speed` and this file's line, switch its car off, and end the run with exit status 3.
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


class UnknownField(_pd.PdConsensus):
    def step(self, inp):
        out = super().step(inp)
        if inp.t >= 1.0:
            return fleet.Output(out.tau, out.reference, speed=1.0)
        return out
