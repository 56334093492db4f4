"""A law that is sometimes late (tests/python_laws.rs, `a_law_slower_than_its_deadline_is_late_and_rejoins`).

It drives like examples/laws/pd_consensus.py, but once every 200 ticks its `step` sleeps 0.05 s
first, beyond a 20 ms `timing.deadline_ms`: the run must log missed deadlines, drive the late car
motors-off meanwhile, take it back when it answers again, and end normally (exit status 0).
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


class Slow(_pd.PdConsensus):
    def __init__(self, ctx):
        super().__init__(ctx)
        self.ticks = 0

    def reset(self):
        self.ticks = 0

    def step(self, inp):
        self.ticks += 1
        if self.ticks % 200 == 0:
            time.sleep(0.05)
        return super().step(inp)
