"""The paper's adaptive NN regulator: the foot-placement regulator plus Ψ_x, Ψ_y."""

from __future__ import annotations

import numpy as np

from controllers.foot_placement import VX, VY, FootPlacementRegulator


def sigmoid(x: np.ndarray) -> np.ndarray:
    """Logistic function."""
    return 1.0 / (1.0 + np.exp(-x))


class AdaptiveRegulator(FootPlacementRegulator):
    """δq_i[k] = Kp_i e_i + Kd_i Δv_i + Ψ_i, with Ψ_i = k_i Ŵ_iᵀ σ(V̂_iᵀ x̄_i) (paper, eq. 9-11).

    x̄_x = [v_x, pitch, e_x, 1] and x̄_y = [v_y, roll, e_y, 1], each normalised by fixed scales.
    V̂ is drawn once from a seeded normal distribution and never learned; Ŵ (one vector per
    direction) starts at zero, or at saved weights, and learns once per step by the delta rule
    ΔŴ_i = −γ E_i h_i with E_i the step-averaged velocity error. Ŵ lives in the regulator's
    discrete state, so a run is reproducible and can be restarted from a context.
    """

    def __init__(
        self,
        joint_names: list[str],
        target_velocity: tuple[float, float],
        gains: dict,
        adaptive: dict,
        period: float,
        initial_weights: np.ndarray | None = None,
    ):
        """Draw V̂, declare Ŵ as extra discrete state."""
        n = int(adaptive["neurons"])
        self._neurons = n
        weights = (
            np.zeros((2, n)) if initial_weights is None else np.asarray(initial_weights, float)
        )
        if weights.shape != (2, n):
            raise ValueError(f"adaptive weights must have shape (2, {n}), got {weights.shape}")
        super().__init__(joint_names, target_velocity, gains, period, extra_state=weights.ravel())
        rng = np.random.default_rng(int(adaptive["seed"]))
        self._V = rng.normal(size=(2, 4, n))  # direction, input, neuron
        self._k = np.array([adaptive["k_x"], adaptive["k_y"]], dtype=float)
        self._gamma = float(adaptive["learning_rate"])
        self._scale = np.array(
            [adaptive["velocity_scale"], adaptive["angle_scale"], adaptive["error_scale"], 1.0]
        )

    def hidden(self, direction: int, velocity: float, angle: float, error: float) -> np.ndarray:
        """h = σ(V̂ᵀ x̄) for one direction (0: x, 1: y)."""
        x = np.array([velocity, angle, error, 1.0]) / self._scale
        return sigmoid(x @ self._V[direction])

    def weights(self, s: np.ndarray) -> np.ndarray:
        """Ŵ as (2, neurons) from a state vector."""
        return s[self._extra].reshape(2, self._neurons)

    def correction(self, s: np.ndarray, error: np.ndarray, context) -> np.ndarray:
        """Ψ for this step, after learning from the error of the step that just ended."""
        roll, pitch = self.torso_port.Eval(context)
        W = self.weights(s).copy()
        psi = np.zeros(2)
        for i, (velocity, angle) in enumerate(((s[VX], pitch), (s[VY], roll))):
            h = self.hidden(i, velocity, angle, error[i])
            W[i] -= self._gamma * error[i] * h
            psi[i] = self._k[i] * W[i] @ h
        if context.get_time() < self._on[0]:  # the forward part learns once it is switched on
            W[0] = self.weights(s)[0]
            psi[0] = 0.0
        s[self._extra] = W.ravel()
        return psi

    def weight_norms(self, s: np.ndarray) -> np.ndarray:
        """|Ŵ_x|, |Ŵ_y|."""
        return np.linalg.norm(self.weights(s), axis=1)
