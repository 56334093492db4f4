"""A law file without the class the scenario names (tests/python_laws.rs,
`a_python_law_that_cannot_load_is_bad_input_before_anything_starts`).

The scenario asks for `python:tests/laws/no_class.py:NoSuchClass`; this module loads but defines
only `SomethingElse`: the launcher must refuse the run as bad input (exit status 2) before any
process starts, naming no_class.py and NoSuchClass.
"""


class SomethingElse:
    def __init__(self, ctx):
        pass

    def step(self, inp):
        return {"tau": (0.0, 0.0), "reference": (0.0, 0.0, 0.0)}

    def reset(self):
        pass
