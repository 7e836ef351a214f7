"""Poincaré return maps: fixed point, Jacobian by finite differences, multipliers.

A return map P takes the state at a Poincaré section to the state at the section's next
crossing. A periodic orbit is a fixed point z* = P(z*); it is locally stable when every
eigenvalue (multiplier) of the Jacobian ∂P/∂z at z* has modulus below 1, and a perturbation
then shrinks by about the largest modulus per return.

The map is given as a batch function, (m, n) states to (m, n) images, so that a simulator may
run the m returns in parallel. The Jacobian is taken by central differences at several
perturbation sizes: too large, and the map's curvature biases it; too small, and the
simulator's own error (tolerances, time steps, contact switching) swamps it. The convergence
check keeps the size at which the largest modulus changes least against its neighbour, and
that change is the accuracy claimed for it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from exotools.errors import ExotoolsError

#: (m, n) section states -> their (m, n) images one return later
BatchMap = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class PerturbationCheck:
    """The largest multiplier modulus at one perturbation size, and its change from the
    previous (larger) size."""

    perturbation: float
    largest_modulus: float
    change: float | None


@dataclass(frozen=True)
class Linearization:
    """The return map linearized at its fixed point.

    `residual` is |P(z*) − z*| (∞-norm, in the section's coordinates); `multipliers` are the
    Jacobian's eigenvalues, largest modulus first; `accuracy` is the convergence check's change
    of the largest modulus at the chosen `perturbation` (None with a single size).
    """

    fixed_point: np.ndarray
    residual: float
    jacobian: np.ndarray
    multipliers: np.ndarray
    perturbation: float
    accuracy: float | None
    checks: tuple[PerturbationCheck, ...]
    dropped: tuple[float, ...] = ()  # sizes whose returns failed (NaN), left out of the check

    @property
    def largest_modulus(self) -> float:
        """The spectral radius: below 1, the orbit is locally stable."""
        return float(np.abs(self.multipliers[0]))


def sorted_multipliers(jacobian: np.ndarray) -> np.ndarray:
    """The eigenvalues of `jacobian`, largest modulus first."""
    values = np.linalg.eigvals(jacobian)
    return values[np.argsort(-np.abs(values), kind="stable")]


class ReturnFellError(ExotoolsError):
    """A return that must succeed failed (NaN: the stride fell): the point the linearization
    starts from, or every perturbed return, has no image. The loop has no orbit there."""


def _checked(images: np.ndarray, states: np.ndarray, allow_nan: bool = False) -> np.ndarray:
    """The images as floats, of the states' shape; NaN (a failed return) only if allowed."""
    images = np.asarray(images, dtype=float)
    if images.shape != states.shape:
        raise ExotoolsError(f"the return map gave {images.shape} images for {states.shape} states")
    if not allow_nan and not np.all(np.isfinite(images)):
        raise ReturnFellError("the return map gave NaN or infinity (did a return fail?)")
    return images


def central_difference_states(point: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """The 2n states z ± h_i e_i of a central-difference Jacobian, + before − per coordinate."""
    n = len(point)
    states = np.repeat(point[None, :], 2 * n, axis=0)
    states[0::2][np.arange(n), np.arange(n)] += steps
    states[1::2][np.arange(n), np.arange(n)] -= steps
    return states


def central_difference_jacobian(images: np.ndarray, steps: np.ndarray) -> np.ndarray:
    """∂P/∂z from the images of `central_difference_states`."""
    return ((images[0::2] - images[1::2]) / (2.0 * steps)).T


def _jacobian_at(step: BatchMap, z: np.ndarray, steps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(P(z), ∂P/∂z by central differences), in one call of `step`."""
    batch = np.vstack([z[None, :], central_difference_states(z, steps)])
    images = _checked(step(batch), batch)
    return images[0], central_difference_jacobian(images[1:], steps)


def linearize(
    step: BatchMap,
    guess: np.ndarray,
    perturbations: Sequence[float],
    scales: np.ndarray | None = None,
    newton_iterations: int = 1,
    tolerance: float = 0.0,
) -> Linearization:
    """The fixed point near `guess`, and the return map's Jacobian and multipliers there.

    `perturbations` are relative sizes, largest first; coordinate i is perturbed by
    perturbation · scales[i]. While |P(z) − z| exceeds `tolerance`, up to `newton_iterations`
    Newton steps z ← z − (J − I)⁻¹ (P(z) − z) move the point (an unstable orbit is found that
    way too, where simulating does not converge), with J at the middle size. At the point
    reached, the Jacobian is taken at every size (2n returns each, all in one call of `step`):
    the convergence check keeps the size (not an end, with three or more) whose largest modulus
    differs least from its neighbours', and the larger of those differences is the accuracy
    claimed. A size at which a return fails (NaN: a perturbed stride fell) leaves the check and
    is listed in `dropped`.
    """
    z = np.asarray(guess, dtype=float).copy()
    n = len(z)
    sizes = [float(p) for p in perturbations]
    if not sizes or any(not (np.isfinite(p) and p > 0) for p in sizes):
        raise ExotoolsError(f"perturbations must be positive numbers, got {perturbations!r}")
    if sorted(sizes, reverse=True) != sizes or len(set(sizes)) != len(sizes):
        raise ExotoolsError("perturbations must be distinct and largest first")
    scale = np.ones(n) if scales is None else np.asarray(scales, dtype=float)
    if scale.shape != (n,) or not np.all(scale > 0):
        raise ExotoolsError(f"scales must be {n} positive numbers")

    middle = sizes[len(sizes) // 2] * scale
    if newton_iterations > 0:
        residual = _checked(step(z[None, :]), z[None, :])[0] - z
    for _ in range(newton_iterations):
        if np.max(np.abs(residual)) <= tolerance:
            break
        try:
            _, jacobian = _jacobian_at(step, z, middle)
            candidate = z - np.linalg.solve(jacobian - np.eye(n), residual)
            new_residual = _checked(step(candidate[None, :]), candidate[None, :])[0] - candidate
        except (np.linalg.LinAlgError, ExotoolsError):
            break  # a multiplier at 1, or a perturbed return failed: keep the point we have
        if np.max(np.abs(new_residual)) >= np.max(np.abs(residual)):
            break  # no closer to a fixed point: keep the point we have
        z, residual = candidate, new_residual

    batch = np.vstack([z[None, :]] + [central_difference_states(z, p * scale) for p in sizes])
    images = _checked(step(batch), batch, allow_nan=True)
    if not np.all(np.isfinite(images[0])):
        raise ReturnFellError("the return from the fixed point failed (NaN: did it fall?)")
    # a size whose returns failed (a perturbed stride fell) leaves the check
    blocks = {p: images[1 + 2 * n * k : 1 + 2 * n * (k + 1)] for k, p in enumerate(sizes)}
    dropped = tuple(p for p in sizes if not np.all(np.isfinite(blocks[p])))
    sizes = [p for p in sizes if p not in dropped]
    if not sizes:
        raise ReturnFellError("the returns failed at every perturbation size (NaN: did they fall?)")
    jacobians = [central_difference_jacobian(blocks[p], p * scale) for p in sizes]
    moduli = [float(np.abs(sorted_multipliers(j)[0])) for j in jacobians]
    checks = tuple(
        PerturbationCheck(p, m, None if k == 0 else abs(m - moduli[k - 1]))
        for k, (p, m) in enumerate(zip(sizes, moduli, strict=True))
    )
    chosen, accuracy = 0, None
    if len(sizes) > 1:
        # with three sizes or more, an end (one neighbour, which may agree by chance) is not
        # a candidate
        candidates = range(1, len(sizes) - 1) if len(sizes) > 2 else range(len(sizes))
        spreads = {
            k: max(abs(moduli[k] - moduli[j]) for j in (k - 1, k + 1) if 0 <= j < len(sizes))
            for k in candidates
        }
        chosen = min(spreads, key=spreads.get)
        accuracy = spreads[chosen]
    return Linearization(
        fixed_point=z,
        residual=float(np.max(np.abs(images[0] - z))),
        jacobian=jacobians[chosen],
        multipliers=sorted_multipliers(jacobians[chosen]),
        perturbation=sizes[chosen],
        accuracy=accuracy,
        checks=checks,
        dropped=dropped,
    )
