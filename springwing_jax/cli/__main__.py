"""`python -m springwing_jax.cli`: the same as the `springwing` console script."""

from . import run

run()
