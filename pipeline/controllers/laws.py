"""The control laws and the observer of SPEC §4, once each, as compiled (numba) functions of arrays.

Every built-in controller runs these and nothing else: from Python through `step()` (any
`DynamicsModel`, e.g. the hand-built test arms) and inside a run through the compiled
per-step kernel of `stsmc.pipeline.controllers.compiled` (the PUMA's compiled model). Per
joint, element-wise, with e = q − q_d and x̂₂ the velocity the controller uses:

    S = α e + (x̂₂ − q̇_d)                                                  (eq. 8)
    a_cmd = q̈_d − α(x̂₂ − q̇_d) + corrective accelerations, and τ = M₀(q) a_cmd + C₀(q, x̂₂)x̂₂ + g₀(q)

so τ = U_eq + the corrective terms of each law (see `base.py`):

    TSMC    (eq. 8)   x̂₂ = (q_k − q_{k−1})/Ts         a_cmd = q̈_d − α(x̂₂ − q̇_d) − K_ω sgn S
    ESMC    (eq. 13)  x̂₂ = ẑ₂                         a_cmd = q̈_d − α(x̂₂ − q̇_d) − ẑ₃ − K_B sgn S
    HOSTSMC (eq. 26)  x̂₂ = ẑ₂                         a_cmd = q̈_d − α(x̂₂ − q̇_d) − ẑ₃ − K_C|S|^½ sgn S + Λ
                      Λ(k+1) = Λ(k) − Ts·K sgn S_k     (eq. 24, explicit Euler)

and the 3rd-order super-twisting observer (eq. 14–16 corrected, `observer.py`), explicit Euler,
e₁ = q − ẑ₁, a₀ = M₀⁻¹(q)(τ − C₀(q, ẑ₂)ẑ₂ − g₀(q)) (= a_cmd unless a torque limit clipped τ):

    ẑ₁(k+1) = ẑ₁ + Ts ẑ₂ + Ts k₁L^{1/3} |e₁|^{2/3} sgn e₁
    ẑ₂(k+1) = ẑ₂ + Ts (a₀ + ẑ₃) + Ts k₂L^{2/3} |e₁|^{1/3} sgn e₁
    ẑ₃(k+1) = ẑ₃ + Ts k₃L sgn e₁

A controller's numbers travel as two (rows, n) arrays: `gains` (rows below, filled once by
the controller's constructor) and `state` (its internal states, advanced in place). The
expressions are written in the order the numpy version had them, and numba does not
reassociate or fuse them (no fastmath), so each law gives the same bits as before.
"""

from __future__ import annotations

import numpy as np
from numba import njit

# controller kinds (the compiled kernels branch on them)
TSMC, ESMC, HOSTSMC = 0, 1, 2

# rows of `gains` (n per row)
ALPHA = 0  # α [1/s]
SWITCHING_GAIN = 1  # K_ω (TSMC) or K_B (ESMC) [rad/s²]
ROOT_GAIN = 2  # K_C (HOSTSMC) [rad^½/s^{3/2}]
TS_INTEGRAL_GAIN = 3  # Ts·K (HOSTSMC) [rad/s²]
TS_OBSERVER_GAIN1 = 4  # Ts·k₁L^{1/3}
TS_OBSERVER_GAIN2 = 5  # Ts·k₂L^{2/3}
TS_OBSERVER_GAIN3 = 6  # Ts·k₃L
CONTROL_PERIOD = 7  # Ts [s]
INVERSE_PERIOD = 8  # 1/Ts [1/s]
TORQUE_LIMIT = 9  # |τ_i| ≤ limit_i [N·m]; +inf = no limit
GAIN_ROWS = 10

# rows of `state`
Z1, Z2, Z3 = 0, 1, 2  # observer: position, velocity, uncertainty estimates
TWISTING_INTEGRAL = 3  # Λ (HOSTSMC) [rad/s²]
PREVIOUS_POSITION = 4  # q_{k−1} (TSMC); NaN before the first step
STATE_ROWS = 5


@njit(cache=True)
def backward_difference(q, previous_position, inverse_period):
    """TSMC's x̂₂ = (q_k − q_{k−1})/Ts; 0 at the first step (the robot starts at rest)."""
    if np.isnan(previous_position[0]):
        return np.zeros_like(q)
    return (q - previous_position) * inverse_period


@njit(cache=True)
def sliding_variable(q, velocity_estimate, q_d, v_d, alpha):
    """S = α e + (x̂₂ − q̇_d) and the velocity error x̂₂ − q̇_d."""
    velocity_error = velocity_estimate - v_d
    return alpha * (q - q_d) + velocity_error, velocity_error


@njit(cache=True)
def tsmc_acceleration(a_d, velocity_error, sliding, alpha, switching_gain):
    """eq. 8: q̈_d − α(x̂₂ − q̇_d) − K_ω sgn S."""
    return a_d - alpha * velocity_error - switching_gain * np.sign(sliding)


@njit(cache=True)
def esmc_acceleration(a_d, velocity_error, sliding, z3, alpha, switching_gain):
    """eq. 13: q̈_d − α(ẑ₂ − q̇_d) − ẑ₃ − K_B sgn S."""
    return a_d - alpha * velocity_error - z3 - switching_gain * np.sign(sliding)


@njit(cache=True)
def hostsmc_acceleration(a_d, velocity_error, sliding, z3, twisting_integral, alpha, root_gain):
    """eq. 26: q̈_d − α(ẑ₂ − q̇_d) − ẑ₃ − K_C|S|^½ sgn S + Λ."""
    return (
        a_d
        - alpha * velocity_error
        - z3
        - root_gain * np.sqrt(np.abs(sliding)) * np.sign(sliding)
        + twisting_integral
    )


@njit(cache=True)
def twisting_integral_next(twisting_integral, sliding, ts_integral_gain):
    """eq. 24, explicit Euler: Λ(k+1) = Λ(k) − Ts·K sgn S_k."""
    return twisting_integral - ts_integral_gain * np.sign(sliding)


@njit(cache=True)
def observer_next(z1, z2, z3, q, nominal_acceleration, ts, ts_gain1, ts_gain2, ts_gain3):
    """One explicit-Euler step of the observer (eq. 14–16 corrected): ẑ(k+1) from ẑ(k), q_k and
    a₀ = M₀⁻¹(q)(τ − C₀(q, ẑ₂)ẑ₂ − g₀(q))."""
    root = np.cbrt(q - z1)  # |e₁|^{1/3} sgn(e₁); then |e₁|^{2/3} sgn(e₁) = root·|root|
    next_z1 = z1 + (ts * z2 + ts_gain1 * root * np.abs(root))
    next_z2 = z2 + (ts * (nominal_acceleration + z3) + ts_gain2 * root)
    next_z3 = z3 + ts_gain3 * np.sign(root)
    return next_z1, next_z2, next_z3


@njit(cache=True)
def control_law(kind, q, q_d, v_d, a_d, gains, state):
    """(S, x̂₂, a_cmd) of controller `kind` at the measured q and the reference (q_d, q̇_d, q̈_d),
    from its gains and its states at t_k (not changed here)."""
    alpha = gains[ALPHA]
    if kind == TSMC:
        velocity_estimate = backward_difference(q, state[PREVIOUS_POSITION], gains[INVERSE_PERIOD])
    else:
        velocity_estimate = state[Z2].copy()
    sliding, velocity_error = sliding_variable(q, velocity_estimate, q_d, v_d, alpha)
    if kind == TSMC:
        acceleration = tsmc_acceleration(a_d, velocity_error, sliding, alpha, gains[SWITCHING_GAIN])
    elif kind == ESMC:
        acceleration = esmc_acceleration(
            a_d, velocity_error, sliding, state[Z3], alpha, gains[SWITCHING_GAIN])
    else:
        acceleration = hostsmc_acceleration(
            a_d, velocity_error, sliding, state[Z3], state[TWISTING_INTEGRAL], alpha,
            gains[ROOT_GAIN])
    return sliding, velocity_estimate, acceleration


@njit(cache=True)
def advance_state(kind, q, nominal_acceleration, sliding, gains, state):
    """States at t_{k+1} from step k (in place): the last position (TSMC), the observer from q_k
    and a₀ (ESMC, HOSTSMC), Λ (HOSTSMC)."""
    if kind == TSMC:
        state[PREVIOUS_POSITION] = q
        return
    z1, z2, z3 = observer_next(
        state[Z1], state[Z2], state[Z3], q, nominal_acceleration, gains[CONTROL_PERIOD],
        gains[TS_OBSERVER_GAIN1], gains[TS_OBSERVER_GAIN2], gains[TS_OBSERVER_GAIN3])
    state[Z1], state[Z2], state[Z3] = z1, z2, z3
    if kind == HOSTSMC:
        state[TWISTING_INTEGRAL] = twisting_integral_next(
            state[TWISTING_INTEGRAL], sliding, gains[TS_INTEGRAL_GAIN])
