"""The paper's adaptive NN regulator: the foot-placement regulator plus Ψ_x, Ψ_y."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controllers import foot_placement_law as law
from controllers.config import AdaptiveConfig, FootPlacementConfig
from controllers.foot_placement import FootPlacementRegulator, StepMemory


def sigmoid(x: np.ndarray) -> np.ndarray:
    """Logistic function."""
    return 1.0 / (1.0 + np.exp(-x))


class AdaptiveRegulator(FootPlacementRegulator):
    """δq_i[k] = Kp_i e_i + Kd_i Δv_i + Ψ_i, with Ψ_i = k_i Ŵ_iᵀ σ(V̂_iᵀ x̄_i) (paper, eq. 9-11).

    x̄_x = [v_x, pitch, e_x, 1] and x̄_y = [v_y, roll, e_y, 1], each normalised by fixed scales.
    V̂ is drawn once from a seeded normal distribution and never learned; Ŵ (one vector per
    direction) starts at zero, or at saved weights, and learns once per step by the delta rule
    ΔŴ_i = −γ (E_i h_i + σ Ŵ_i) with E_i the step's velocity error (`velocity_measure`) and σ the
    leakage (0 in the
    paper; σ > 0 is the σ-modification, which bounds Ŵ). Ŵ is its own discrete-state group,
    so a run is reproducible and can be restarted from a context. The forward network learns
    only once the forward regulator is on, the lateral one from `lateral_learning_on_at_s`
    (0, from the start, in the paper).
    """

    def __init__(
        self,
        *,
        joint_names: Sequence[str],
        gains: FootPlacementConfig,
        network: AdaptiveConfig,
        sample_period: float,
        initial_weights: np.ndarray | None = None,
    ):
        """Draw V̂, declare Ŵ as discrete state."""
        n = network.neurons
        weights = np.zeros((2, n)) if initial_weights is None else np.array(initial_weights, float)
        if weights.shape != (2, n):
            raise ValueError(f"adaptive weights must have shape (2, {n}), got {weights.shape}")
        if not np.all(np.isfinite(weights)):
            raise ValueError("adaptive weights must be finite")
        self._neurons = n
        super().__init__(joint_names=joint_names, gains=gains, sample_period=sample_period)
        self._weights = self.DeclareDiscreteState(weights.ravel())
        rng = np.random.default_rng(network.seed)
        self._V = rng.normal(size=(2, 4, n))  # direction, input, neuron
        self._k = np.array([network.k_x, network.k_y])
        self._gamma = network.learning_rate
        self._leakage = network.leakage
        # the forward network learns once the forward regulator is on; the lateral one from
        # the lateral regulator's start, or later (`lateral_learning_on_at_s`, not the paper's)
        self._learning_on = np.array(
            [self._on[0], max(self._on[1], network.lateral_learning_on_at_s)]
        )
        self._scale = np.array(
            [network.velocity_scale, network.angle_scale, network.error_scale, 1.0]
        )

    def hidden(self, direction: int, velocity: float, angle: float, error: float) -> np.ndarray:
        """h = σ(V̂ᵀ x̄) for one direction (0: x, 1: y)."""
        x = np.array([velocity, angle, error, 1.0]) / self._scale
        return sigmoid(x @ self._V[direction])

    def weights(self, context) -> np.ndarray:
        """Ŵ as (2, neurons), from this system's own context."""
        return (
            context.get_discrete_state(self._weights).get_value().reshape(2, self._neurons).copy()
        )

    def correction(self, context, discrete_state, memory: StepMemory, error: np.ndarray):
        """Ψ for this step, after learning from the error of the step that just ended."""
        roll, pitch = self.torso_port.Eval(context)
        W = self.weights(context)
        learning = context.get_time() >= self._learning_on
        psi = np.zeros(2)
        for i, (velocity, angle) in enumerate(((memory.vx, pitch), (memory.vy, roll))):
            if not learning[i]:
                continue
            h = self.hidden(i, velocity, angle, error[i])
            W[i] = law.delta_rule(W[i], h, error[i], self._gamma, self._leakage)
            psi[i] = self._k[i] * W[i] @ h
        discrete_state.get_mutable_vector(self._weights).SetFromVector(W.ravel())
        return psi

    def weight_norms(self, context) -> np.ndarray:
        """|Ŵ_x|, |Ŵ_y|."""
        return np.linalg.norm(self.weights(context), axis=1)
