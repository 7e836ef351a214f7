"""exotools.stability: return-map multipliers against answers known in closed form."""

import numpy as np
import pytest
from scipy.linalg import expm

from exotools.errors import ExotoolsError
from exotools.stability.reference_maps import LinearFlowMap, RimlessWheelMap
from exotools.stability.return_map import linearize


def test_rimless_wheel_multiplier_is_cos2_2alpha_to_the_claimed_accuracy():
    wheel = RimlessWheelMap()
    # start off the fixed point: the Newton step must find it
    result = linearize(
        wheel,
        np.array([1.1 * wheel.fixed_point]),
        (3e-2, 1e-2, 3e-3, 1e-3, 3e-4),
        newton_iterations=5,
    )
    assert result.fixed_point[0] == pytest.approx(wheel.fixed_point, rel=1e-6)
    assert result.residual < 1e-8
    assert result.accuracy is not None and result.accuracy < 1e-4
    assert abs(result.largest_modulus - wheel.multiplier) <= result.accuracy
    assert wheel.multiplier == pytest.approx(0.5)  # α = π/8: a value to check the formula by


def test_linear_flow_multipliers_are_the_monodromy_eigenvalues():
    A = np.array([[-0.3, 2.0, 0.0], [-2.0, -0.3, 0.0], [0.0, 0.0, 0.4]])
    period = 1.3
    flow = LinearFlowMap(A, period)
    result = linearize(flow, np.zeros(3), (1e-1, 1e-2), newton_iterations=0)
    np.testing.assert_allclose(result.jacobian, expm(A * period), atol=1e-7)
    expected = np.linalg.eigvals(expm(A * period))
    expected = expected[np.argsort(-np.abs(expected))]
    np.testing.assert_allclose(result.multipliers, expected, atol=1e-7)
    assert result.largest_modulus == pytest.approx(np.exp(0.4 * period), rel=1e-7)  # unstable


def test_linearize_refuses_bad_perturbations_and_failed_returns():
    flow = LinearFlowMap(-np.eye(2), 1.0)
    with pytest.raises(ExotoolsError, match="largest first"):
        linearize(flow, np.zeros(2), (1e-3, 1e-2))
    with pytest.raises(ExotoolsError, match="positive"):
        linearize(flow, np.zeros(2), (float("nan"),))
    with pytest.raises(ExotoolsError, match="NaN"):
        linearize(lambda s: np.full_like(s, np.nan), np.zeros(2), (1e-3,))
