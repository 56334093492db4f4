"""A law that imports a module which is not installed (tests/python_laws.rs,
`a_python_law_that_cannot_load_is_bad_input_before_anything_starts`).

The import below fails with ModuleNotFoundError: the launcher must refuse the run as bad input
(exit status 2) before any process starts, naming needs_module.py and its line, and say how to
install the module into the interpreter it uses (`pip install`).
"""
import fleet_test_missing_dependency  # noqa: F401  (no such module, on purpose)


class NeedsModule:
    def __init__(self, ctx):
        pass

    def step(self, inp):
        return {"tau": (0.0, 0.0), "reference": (0.0, 0.0, 0.0)}

    def reset(self):
        pass
