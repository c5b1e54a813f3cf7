"""Shared type aliases (jaxtyping)."""

from jaxtyping import Array, ArrayLike, Float, Int

Scalar = Float[Array, ""]
ScalarLike = float | Float[ArrayLike, ""]
State = Float[Array, " state"]
Nodes = Float[Array, "node state"]

__all__ = ["Array", "ArrayLike", "Float", "Int", "Scalar", "ScalarLike", "State", "Nodes"]
