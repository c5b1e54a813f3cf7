"""Test configuration: float64 and strict dtype promotion everywhere; `helpers` importable.

The package enables float64 on import; doing it here too makes the tests independent of import
order (scipy references and numpy comparisons are built before any package call). Strict
promotion (STYLE.md) turns any silent int/float, float32/float64 or real/complex mixing in the
engine into an error instead of a quiet loss of precision.
"""

import os
import sys

import jax

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")

sys.path.insert(0, os.path.dirname(__file__))
