"""Hand values and exact Jacobians computed in numpy to Drake's MathematicalProgram."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff

# fn(parts, jac) -> (value, [Jacobian block per part] or None)
BlockFunction = Callable[[list[np.ndarray], bool], tuple[np.ndarray, list[np.ndarray] | None]]


def _split(x: np.ndarray, sizes: Sequence[int]) -> list[np.ndarray]:
    return np.split(x, np.cumsum(sizes)[:-1])


def block_evaluator(fn: BlockFunction, sizes: Sequence[int]) -> Callable:
    """A Drake constraint/cost callable from a function of variable blocks.

    Drake passes float arrays when only values are needed and AutoDiffXd arrays when it wants
    gradients; in that case the analytical block Jacobians are chained with the input's.
    """

    def evaluate(x):
        if x.dtype == object:
            values = ExtractValue(x).ravel()
            r, blocks = fn(_split(values, sizes), True)
            J = np.hstack(blocks)
            grad = ExtractGradient(x)
            return InitializeAutoDiff(np.atleast_1d(r), J @ grad).ravel()
        r, _ = fn(_split(np.asarray(x, dtype=float), sizes), False)
        return np.atleast_1d(r)

    return evaluate


def scalar_cost_evaluator(fn: BlockFunction, sizes: Sequence[int]) -> Callable:
    """Like :func:`block_evaluator`, for a cost: returns a scalar."""
    vector = block_evaluator(fn, sizes)

    def evaluate(x):
        return vector(x)[0]

    return evaluate
