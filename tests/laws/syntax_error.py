"""A law file that does not compile (tests/python_laws.rs,
`a_python_law_that_cannot_load_is_bad_input_before_anything_starts`).

Line 14 (`def step(self, inp) ->:`) is a syntax error: the launcher must refuse the run as bad
input (exit status 2) before any process starts, naming `syntax_error.py:14` and SyntaxError.
"""


class SyntaxError:
    def __init__(self, ctx):
        self.ctx = ctx

    # The syntax error: a return annotation without its expression.
    def step(self, inp) ->:
        return None

    def reset(self):
        pass
