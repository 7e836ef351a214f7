"""SE_K(3) helpers against scipy's matrix exponential and logarithm, and their identities."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm, logm

from controllers import lie_group as lg


@pytest.mark.parametrize("k", [1, 2, 4])
def test_exp_and_log_match_the_matrix_functions(k):
    rng = np.random.default_rng(k)
    for scale in (1e-9, 1e-3, 0.5, 1.5):
        xi = rng.normal(size=3 + 3 * k) * scale
        angle = np.linalg.norm(xi[:3])
        if angle > 3.0:  # log returns rotations of at most π
            xi[:3] *= 3.0 / angle
        X = lg.exp(xi)
        np.testing.assert_allclose(X, expm(lg.hat(xi)), atol=1e-12)
        np.testing.assert_allclose(lg.log(X), xi, atol=1e-9 * max(1.0, scale))
        if scale > 1e-6:
            np.testing.assert_allclose(lg.hat(lg.log(X)), np.real(logm(X)), atol=1e-8)


def test_adjoint_and_inverse_identities():
    rng = np.random.default_rng(3)
    X = lg.exp(rng.normal(size=9))
    xi = rng.normal(size=9) * 0.3
    # X exp(ξ) X⁻¹ = exp(Ad_X ξ)
    np.testing.assert_allclose(
        X @ lg.exp(xi) @ lg.inverse(X), lg.exp(lg.adjoint(X) @ xi), atol=1e-12
    )
    np.testing.assert_allclose(X @ lg.inverse(X), np.eye(5), atol=1e-12)
    # Ad is a homomorphism
    Y = lg.exp(rng.normal(size=9))
    np.testing.assert_allclose(lg.adjoint(X @ Y), lg.adjoint(X) @ lg.adjoint(Y), atol=1e-12)
    np.testing.assert_allclose(
        lg.so3_left_jacobian(xi[:3]) @ lg.so3_left_jacobian_inverse(xi[:3]), np.eye(3), atol=1e-12
    )
