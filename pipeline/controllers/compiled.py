"""One control step of a run, compiled: what the simulation's adapter calls every Ts.

`control_step` does, for control instant k, everything that used to be ~20 numpy calls and
three Drake model calls from Python: measure q (noise, encoder), run the controller's law
(`laws.control_law`), form τ = M₀(q) a_cmd + C₀(q, x̂₂)x̂₂ + g₀(q) by one inverse-dynamics pass
of the compiled nominal model (`stsmc.models.rigid_body`), clip it to the torque limit (then
the observer's a₀ is solved for, as the applied τ requires), advance the states
(`laws.advance_state`), record the step, and check divergence. Python pays one call into
it per step (≈ 1 µs), which keeps a run's cost near its plant's (issue 15, SPEC §8).

`record` holds one row per control instant, channels below (n values each).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from stsmc.models.kernel_cache import use_source_keyed_cache
from stsmc.models.rigid_body import dynamics_terms, inverse_dynamics_into, unpack_tree
from stsmc.pipeline.controllers.laws import (
    ESMC,
    HOSTSMC,
    TORQUE_LIMIT,
    Z1,
    Z2,
    Z3,
    advance_state,
    control_law,
)

use_source_keyed_cache()  # before any @njit(cache=True) below (models/kernel_cache.py)

# channels of `record` (record[k, channel] is an n-vector)
POSITION, VELOCITY, TORQUE, SLIDING, VELOCITY_ESTIMATE, RECORD_Z1, RECORD_Z2, RECORD_Z3 = range(8)
RECORD_CHANNELS = 8


@njit(cache=True)
def measure(q, k, noise, resolution):
    """q as the controller measures it at step k: plus noise[k] (no noise: `noise` has no
    rows), rounded to the encoder's resolution (none: 0)."""
    measured = q.copy()
    if noise.shape[0] > 0:
        measured = measured + noise[k]
    if resolution[0] > 0.0:
        measured = np.rint(measured / resolution) * resolution
    return measured


@njit(cache=True)
def applied_torque(tree, q, velocity_estimate, commanded_acceleration, torque_limit, tau):
    """τ = M₀(q) a_cmd + C₀(q, x̂₂)x̂₂ + g₀(q), clipped to ±torque_limit, into `tau`; returns
    a₀: a_cmd itself unless the limit clipped τ, then M₀⁻¹(τ − C₀x̂₂ − g₀) (the observer needs
    the applied τ)."""
    model = unpack_tree(tree, q.shape[0])
    inverse_dynamics_into(*model, q, velocity_estimate, commanded_acceleration, 1.0, tau)
    clipped = False
    for i in range(tau.shape[0]):
        if tau[i] > torque_limit[i]:
            tau[i], clipped = torque_limit[i], True
        elif tau[i] < -torque_limit[i]:
            tau[i], clipped = -torque_limit[i], True
    if not clipped:
        return commanded_acceleration
    mass_matrix, coriolis, gravity = dynamics_terms(*model, q, velocity_estimate)
    return np.linalg.solve(mass_matrix, tau - (coriolis + gravity))


@njit(cache=True)
def within_bounds(q, q_d, tau, max_joint_error, max_torque):
    """|q − q_d| ≤ max_joint_error and |τ| ≤ max_torque on every joint; NaN fails both
    comparisons, so a non-finite state or torque is out of bounds too."""
    for i in range(q.shape[0]):
        if not (abs(q[i] - q_d[i]) <= max_joint_error and abs(tau[i]) <= max_torque):
            return False
    return True


@njit(cache=True)
def control_step(kind, k, x, times, t, record, reference, noise, resolution, gains, state, tree,
                 max_joint_error, max_torque):
    """Step k at time t from the plant state x = (q, q̇): returns True, or False when the run
    diverged (|q − q_d| or |τ| beyond its bound, or not finite). τ_k is record[k, TORQUE]."""
    n = record.shape[2]
    row = record[k]
    q_true = x[:n]
    q_d, v_d, a_d = reference[0, k], reference[1, k], reference[2, k]
    q = measure(q_true, k, noise, resolution)
    if kind == ESMC or kind == HOSTSMC:  # observer states at t_k, before this step's update
        row[RECORD_Z1] = state[Z1]
        row[RECORD_Z2] = state[Z2]
        row[RECORD_Z3] = state[Z3]
    acceleration = np.empty(n)
    control_law(kind, q, q_d, v_d, a_d, gains, state, row[SLIDING], row[VELOCITY_ESTIMATE],
                acceleration)
    nominal_acceleration = applied_torque(tree, q, row[VELOCITY_ESTIMATE], acceleration,
                                          gains[TORQUE_LIMIT], row[TORQUE])
    advance_state(kind, q, nominal_acceleration, row[SLIDING], gains, state)
    times[k] = t
    row[POSITION] = q_true
    row[VELOCITY] = x[n:]
    return within_bounds(q_true, q_d, row[TORQUE], max_joint_error, max_torque)
