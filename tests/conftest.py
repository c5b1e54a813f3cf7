"""Test configuration: float64 everywhere, and `helpers` importable from every test file.

The package already enables float64 on import; doing it here too makes the tests independent of
import order (scipy references and numpy comparisons are built before any package call).

STYLE.md asks for strict dtype promotion here as well. It is NOT switched on: the package does
not run under `jax_numpy_dtype_promotion="strict"` (the fixed-step integrator multiplies the
integer step index by the float step size), so enabling it would fail every test for a reason
unrelated to what each test checks. See the report that introduced these tests.
"""

import os
import sys

import jax

jax.config.update("jax_enable_x64", True)

sys.path.insert(0, os.path.dirname(__file__))
