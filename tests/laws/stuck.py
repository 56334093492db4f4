"""A law that never returns (tests/python_laws.rs, `a_law_stuck_forever_is_late_and_the_run_still_ends`).

It drives like examples/laws/pd_consensus.py until t = 1 s, then its `step` sleeps forever: the
launcher must say once that agent 1 is stuck in `step`, let the plant drive the car motors-off,
and still end the run (exit status 3) with a whole log and nothing left in /dev/shm.
"""
import importlib.util
import os
import time

_here = os.path.dirname(os.path.abspath(__file__))
_spec = importlib.util.spec_from_file_location(
    "pd_consensus", os.path.join(_here, "..", "..", "examples", "laws", "pd_consensus.py")
)
_pd = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_pd)


class Stuck(_pd.PdConsensus):
    def step(self, inp):
        if inp.t >= 1.0:
            while True:
                time.sleep(1)
        return super().step(inp)
