"""A law that raises (tests/python_laws.rs, `a_python_law_that_raises_is_excluded_and_the_team_re_forms`).

It drives like examples/laws/pd_consensus.py until t = 5 s, then its `step` raises
RuntimeError("boom"): the launcher must switch its car off (health 0, excluded) with a law_failed
event naming this file and line, the run go on to its end (exit status 3), and the DFTFC cars of
tests/laws/mixed.toml re-form without it.
"""
import importlib.util
import os

_here = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "pd_consensus", os.path.join(_here, "..", "..", "examples", "laws", "pd_consensus.py")
)
_pd = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_pd)


class Raises(_pd.PdConsensus):
    def step(self, inp):
        if inp.t >= 5.0:
            raise RuntimeError("boom")
        return super().step(inp)
