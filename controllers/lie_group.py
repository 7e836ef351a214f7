"""The matrix Lie group SE_K(3) of the invariant EKF: exp, log and adjoint.

An element is the (3+K)×(3+K) matrix [[R, x_1 … x_K], [0, I_K]] with R ∈ SO(3); its tangent
vector is ξ = [φ, ν_1, …, ν_K] ∈ R^(3+3K). SE_2(3) holds (R, v, p); SE_{2+K}(3) adds K contact
points (Hartley et al., IJRR 2020). exp, the adjoint and J_l are the filter's own compiled ones
(`controllers.inekf_kernel`); log and the inverse, which the filter does not need, are here.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from controllers import inekf_kernel as kernel


def skew(w: np.ndarray) -> np.ndarray:
    """[w]×."""
    return pin.skew(np.asarray(w, dtype=float))


def so3_left_jacobian(phi: np.ndarray) -> np.ndarray:
    """J_l(φ) = Σ [φ]×^n / (n+1)!, closed form."""
    return kernel.so3_series(np.asarray(phi, dtype=float))[1]


def so3_left_jacobian_inverse(phi: np.ndarray) -> np.ndarray:
    """J_l(φ)⁻¹, closed form."""
    phi = np.asarray(phi, dtype=float)
    angle = np.linalg.norm(phi)
    S = skew(phi)
    if angle < 1e-8:
        return np.eye(3) - 0.5 * S + S @ S / 12.0
    half = 0.5 * angle
    return np.eye(3) - 0.5 * S + (1 - half / np.tan(half)) / angle**2 * S @ S


def hat(xi: np.ndarray) -> np.ndarray:
    """The Lie-algebra matrix of ξ = [φ, ν_1 … ν_K]."""
    xi = np.asarray(xi, dtype=float)
    k = (len(xi) - 3) // 3
    out = np.zeros((3 + k, 3 + k))
    out[:3, :3] = skew(xi[:3])
    for i in range(k):
        out[:3, 3 + i] = xi[3 + 3 * i : 6 + 3 * i]
    return out


def exp(xi: np.ndarray) -> np.ndarray:
    """exp: R^(3+3K) → SE_K(3)."""
    return kernel.se_exp(np.asarray(xi, dtype=float))


def log(X: np.ndarray) -> np.ndarray:
    """log: SE_K(3) → R^(3+3K)."""
    k = X.shape[0] - 3
    phi = pin.log3(X[:3, :3])
    Jinv = so3_left_jacobian_inverse(phi)
    return np.concatenate([phi, *[Jinv @ X[:3, 3 + i] for i in range(k)]])


def adjoint(X: np.ndarray) -> np.ndarray:
    """Ad_X, with X exp(ξ) X⁻¹ = exp(Ad_X ξ)."""
    return kernel.adjoint(np.ascontiguousarray(X, dtype=float))


def inverse(X: np.ndarray) -> np.ndarray:
    """X⁻¹ = [[Rᵀ, −Rᵀ x_i], [0, I]]."""
    out = np.eye(X.shape[0])
    R = X[:3, :3]
    out[:3, :3] = R.T
    out[:3, 3:] = -R.T @ X[:3, 3:]
    return out
