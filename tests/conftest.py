"""Test configuration: float64, strict dtype and rank promotion, runtime type checks.

The package enables float64 on import; doing it here too makes the tests independent of import
order (scipy references and numpy comparisons are built before any package call). Strict dtype
promotion turns any silent int/float, float32/float64 or real/complex mixing in the engine into
an error instead of a quiet loss of precision, and `jax_numpy_rank_promotion = "raise"` does the
same for implicit broadcasting between arrays of different ranks. The public functions and
result types are annotated with jaxtyping shapes and dtypes; the import hook below checks them
at run time (with beartype) in every test, as optimistix does.
"""

import os
import sys

import jax
from jaxtyping import install_import_hook

jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
jax.config.update("jax_numpy_rank_promotion", "raise")

# The modules whose annotations are the public contract (models in, results out).
TYPE_CHECKED = [
    "springwing_jax.models.series",
    "springwing_jax.models.parallel",
    "springwing_jax.models.nondimensional",
    "springwing_jax._point",
    "springwing_jax._resonance",
    "springwing_jax._optimise",
]
with install_import_hook(TYPE_CHECKED, "beartype.beartype"):
    import springwing_jax  # noqa: F401

sys.path.insert(0, os.path.dirname(__file__))
