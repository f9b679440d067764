"""High-order super-twisting sliding mode control, HOSTSMC — the paper's method (method §4,
paper eq. 19–27).

    x̂₂ = ẑ₂,  S = α e + (ẑ₂ − q̇_d)
    τ = U_eq − M₀(q) ẑ₃ + M₀(q)(−K_C |S|^{1/2} sgn(S) + Λ)             (eq. 26: U_eq + U_A + U_C)
    Λ̇ = −K sgn(S),  Λ(0) = 0                                          (eq. 24)

so Ṡ = −K_C|S|^{1/2} sgn(S) + Λ + (λ − λ̂), the standard super-twisting algorithm (eq. 25;
the paper's eq. 24/26 print the signs of Λ inconsistently, this is method §4's form). Gains: eq. 27
(Moreno & Osorio 2008) or K_C = 1.5√C, K = 1.1C, see `stsmc.pipeline.control.gains`. Λ is integrated by
explicit Euler every Ts, like the observer; Λ(k) is used at step k, then Λ(k+1) = Λ(k) − Ts·K sgn S_k.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from stsmc.pipeline.control import laws
from stsmc.pipeline.control.base import joint_vector
from stsmc.pipeline.control.esmc import ObserverBasedSMC
from stsmc.pipeline.control.observer import LEVANT_GAINS
from stsmc.pipeline.interfaces import DynamicsModel


class HOSTSMC(ObserverBasedSMC):
    """The law is `laws.hostsmc_acceleration` with Λ by `laws.twisting_integral_next`, the
    observer `laws.observer_next`."""

    name = "hostsmc"
    kind = laws.HOSTSMC

    def __init__(
        self,
        model: DynamicsModel,
        *,
        alpha: float | Sequence[float],  # α_i [1/s]
        control_period: float,  # Ts [s]
        root_gain: float | Sequence[float],  # K_C,i, multiplies |S|^{1/2} sgn S [rad^{1/2}/s^{3/2}]
        integral_gain: float | Sequence[float],  # K_i, Λ̇ = −K sgn S [rad/s³]
        observer_lipschitz: float | Sequence[float],  # observer L_i ≥ |λ̇_i| [rad/s³]
        observer_k: Sequence[float] = LEVANT_GAINS,  # (k₁, k₂, k₃) [-]
        torque_limit: float | Sequence[float] | None = None,  # [N·m]; None = off
    ) -> None:
        super().__init__(model, alpha=alpha, control_period=control_period, torque_limit=torque_limit)
        self.root_gain = joint_vector(root_gain, self.num_joints, "root_gain K_C")
        self.integral_gain = joint_vector(integral_gain, self.num_joints, "integral_gain K")
        self.gains[laws.ROOT_GAIN] = self.root_gain
        self.gains[laws.TS_INTEGRAL_GAIN] = self.control_period * self.integral_gain  # Ts·K
        self.attach_observer(model, lipschitz=observer_lipschitz, k=observer_k)

    @property
    def twisting_integral(self) -> np.ndarray:
        """Λ [rad/s²] (a copy), Λ(0) = 0."""
        return self.state[laws.TWISTING_INTEGRAL].copy()
