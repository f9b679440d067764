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

from stsmc.models.rigid_body import dynamics_terms, inverse_dynamics, unpack_tree
from stsmc.pipeline.controllers.laws import TORQUE_LIMIT, Z1, Z2, Z3, advance_state, control_law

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
def applied_torque(tree, q, velocity_estimate, commanded_acceleration, torque_limit):
    """(τ, a₀): τ = M₀(q) a_cmd + C₀(q, x̂₂)x̂₂ + g₀(q), clipped to ±torque_limit; a₀ is a_cmd
    itself unless the limit clipped τ, then M₀⁻¹(τ − C₀x̂₂ − g₀) (the observer needs the
    applied τ)."""
    model = unpack_tree(tree, q.shape[0])
    tau = inverse_dynamics(*model, q, velocity_estimate, commanded_acceleration, 1.0)
    clipped = np.minimum(np.maximum(tau, -torque_limit), torque_limit)
    if np.array_equal(clipped, tau):
        return tau, commanded_acceleration
    mass_matrix, coriolis, gravity = dynamics_terms(*model, q, velocity_estimate)
    return clipped, np.linalg.solve(mass_matrix, clipped - (coriolis + gravity))


@njit(cache=True)
def control_step(kind, k, x, times, t, record, reference, noise, resolution, gains, state, tree,
                 max_joint_error, max_torque):
    """Step k at time t from the plant state x = (q, q̇): returns True, or False when the run
    diverged (|q − q_d| or |τ| beyond its bound, or not finite). τ_k is record[k, TORQUE]."""
    n = record.shape[2]
    q_true = x[:n]
    q_d, v_d, a_d = reference[0, k], reference[1, k], reference[2, k]
    q = measure(q_true, k, noise, resolution)
    if kind != 0:  # observer states at t_k, before this step's update
        record[k, RECORD_Z1] = state[Z1]
        record[k, RECORD_Z2] = state[Z2]
        record[k, RECORD_Z3] = state[Z3]
    sliding, velocity_estimate, acceleration = control_law(kind, q, q_d, v_d, a_d, gains, state)
    tau, nominal_acceleration = applied_torque(
        tree, q, velocity_estimate, acceleration, gains[TORQUE_LIMIT])
    advance_state(kind, q, nominal_acceleration, sliding, gains, state)
    times[k] = t
    record[k, POSITION] = q_true
    record[k, VELOCITY] = x[n:]
    record[k, TORQUE] = tau
    record[k, SLIDING] = sliding
    record[k, VELOCITY_ESTIMATE] = velocity_estimate
    # NaN fails both comparisons, so a non-finite state or torque is a divergence too
    return np.abs(q_true - q_d).max() <= max_joint_error and np.abs(tau).max() <= max_torque
