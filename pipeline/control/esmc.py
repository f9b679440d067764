"""Estimated-state sliding mode control, ESMC (method §4, paper eq. 13–18).

    x̂₂ = ẑ₂,  S = α e + (ẑ₂ − q̇_d)
    τ = U_eq − M₀(q) ẑ₃ − M₀(q) K_B sgn(S)                             (eq. 13: U_eq + U_A + U_B)

ẑ₂, ẑ₃ come from the 3rd-order super-twisting observer (eq. 14–18, `observer.py`). The
observer removes most of λ (ẑ₃ = λ̂), so Ṡ = −K_B sgn(S) + (λ − λ̂) and K_B only has to
dominate the residual δ ≥ |λ − λ̂| (K_B ≥ ‖Δα‖ in the paper), well below TSMC's K_ω ≥ Γ.
"""

from __future__ import annotations

from collections.abc import Sequence

from stsmc.pipeline.control import laws
from stsmc.pipeline.control.base import SlidingModeController, joint_vector
from stsmc.pipeline.control.observer import LEVANT_GAINS, SuperTwistingObserver
from stsmc.pipeline.interfaces import DynamicsModel


class ObserverBasedSMC(SlidingModeController):
    """A sliding-mode controller whose ẑ₁…ẑ₃ come from the 3rd-order super-twisting observer
    (ESMC, HOSTSMC): the observer shares the controller's state rows Z1…Z3, its Ts·k·L gains
    go into the controller's gain rows, and it is reset with the controller."""

    has_observer = True

    def attach_observer(self, model: DynamicsModel, *, lipschitz: float | Sequence[float],
                        k: Sequence[float]) -> None:
        self.observer = SuperTwistingObserver(
            model, lipschitz=lipschitz, control_period=self.control_period, k=k,
            state=self.state[laws.Z1:laws.Z3 + 1],
        )
        self.gains[laws.TS_OBSERVER_GAIN1] = self.observer.ts_gain1
        self.gains[laws.TS_OBSERVER_GAIN2] = self.observer.ts_gain2
        self.gains[laws.TS_OBSERVER_GAIN3] = self.observer.ts_gain3

    def reset(self, q0) -> None:
        super().reset(q0)
        self.observer.reset(q0)


class ESMC(ObserverBasedSMC):
    """The law is `laws.esmc_acceleration`, the observer `laws.observer_next`."""

    name = "esmc"
    kind = laws.ESMC

    def __init__(
        self,
        model: DynamicsModel,
        *,
        alpha: float | Sequence[float],  # α_i [1/s]
        control_period: float,  # Ts [s]
        switching_gain: float | Sequence[float],  # K_B,i ≥ δ_i [rad/s²]
        observer_lipschitz: float | Sequence[float],  # observer L_i ≥ |λ̇_i| [rad/s³]
        observer_k: Sequence[float] = LEVANT_GAINS,  # (k₁, k₂, k₃) [-]
        torque_limit: float | Sequence[float] | None = None,  # [N·m]; None = off
    ) -> None:
        super().__init__(model, alpha=alpha, control_period=control_period, torque_limit=torque_limit)
        self.switching_gain = joint_vector(switching_gain, self.num_joints, "switching_gain K_B")
        self.gains[laws.SWITCHING_GAIN] = self.switching_gain
        self.attach_observer(model, lipschitz=observer_lipschitz, k=observer_k)
