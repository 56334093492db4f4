"""A law class without `step` (tests/python_laws.rs,
`a_python_law_that_cannot_load_is_bad_input_before_anything_starts`).

`NoStep` has `__init__` and `reset` but no `step`: the launcher must refuse the run as bad input
(exit status 2) before any process starts, naming no_step.py and the missing `step`.
"""


class NoStep:
    def __init__(self, ctx):
        self.ctx = ctx

    def reset(self):
        pass
