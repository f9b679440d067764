"""The compiled twin's kernels (`stsmc.pipeline.sim.twin`): the true plant's derivative, Drake's
fixed-step RK3 step and its step boundaries, and the closed loop that calls the controllers'
compiled step at every control instant. In a file of their own so that an edit of the twin's
Python side does not invalidate the numba cache of every kernel (models/kernel_cache.py)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from stsmc.models.forward_dynamics import forward_dynamics_into
from stsmc.models.kernel_cache import use_source_keyed_cache
from stsmc.models.rigid_body import unpack_tree
from stsmc.pipeline.control.compiled import TORQUE, control_step

use_source_keyed_cache()  # before any @njit(cache=True) below (models/kernel_cache.py)

# Drake's `IntegratorBase::get_stretch_factor()`: a step that would end within this many
# max_steps of the next event ends on the event instead.
STRETCH_FACTOR = 1.01
# rows of the `forces` array the kernels take (n values each)
VISCOUS, COULOMB, SMOOTHING, NEGATIVE_AMPLITUDE, OMEGA, PHASE = range(6)
FORCE_ROWS = 6
# splitmix64's constants (Steele, Lea & Flood 2014): the round-off perturbation's counter-based
# generator, a pure function of (seed, step, component), so a perturbed run is reproducible
# and independent of chunking and workers
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@njit(cache=True)
def next_sample_time(t, period):
    """The first control instant after t: Drake's `GetNextSampleTime` for offset 0."""
    next_k = math.ceil(t / period)
    next_t = next_k * period
    if next_t <= t:
        next_t = (next_k + 1) * period
    return next_t


@njit(cache=True, inline="always")
def uniform_draw(seed, counter, component):
    """A draw in [−1, 1) that is a function of (seed, counter, component) alone: splitmix64's
    finaliser of seed + golden·(counter·64 + component + 1), its top 53 bits."""
    z = np.uint64(seed) + _GOLDEN * (np.uint64(counter) * np.uint64(64) + np.uint64(component)
                                     + np.uint64(1))
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * (2.0 / 9007199254740992.0) - 1.0


@njit(cache=True, _nrt=False)
def perturb_state(x, lagged, lag, perturbation, seed, counter):
    """Monte Carlo arithmetic on the state after one RK3 step (Parker 1997): every component
    x_i ← x_i + x_i·ε·u_i, u_i in [−1, 1) from `uniform_draw(seed, counter, i)`, which rounds to
    a change of at most about one ulp for ε = 2⁻⁵² (the lag's state too, when there is one)."""
    for i in range(x.shape[0]):
        x[i] = x[i] + x[i] * (perturbation * uniform_draw(seed, counter, i))
    if lag > 0.0:
        m = x.shape[0]
        for i in range(lagged.shape[0]):
            lagged[i] = lagged[i] + lagged[i] * (perturbation * uniform_draw(seed, counter, m + i))


@njit(cache=True, inline="always")
def plant_derivative_into(t, x, tau, plant, forces, has_friction, has_disturbance, work,
                          generalized_force, derivative):
    """ẋ = (q̇, q̈) of the true plant at (t, x) under the held actuation τ:
    M q̈ = τ − A sin(ω t + φ) − (F_c tanh(q̇/v_s) + B q̇) − C q̇ − g. `plant`: the true tree's
    arrays (`KinematicTree.arrays` order); `work`: `ForwardDynamicsWork.arrays()`."""
    n = tau.shape[0]
    q, v = x[:n], x[n:]
    for i in range(n):
        f = tau[i]
        if has_disturbance:  # Drake's Sine(−A, ω, φ): (−A)·sin(ω t + φ)
            f += forces[NEGATIVE_AMPLITUDE, i] * np.sin(forces[OMEGA, i] * t + forces[PHASE, i])
        if has_friction:  # DoorHinge: −(F_c·s + F_static·doublet + B·q̇), F_static = 0
            s = np.tanh(v[i] / forces[SMOOTHING, i])
            f += -(forces[COULOMB, i] * s + forces[VISCOUS, i] * v[i])
        generalized_force[i] = f
        derivative[i] = v[i]  # q̇ = v for revolute joints
    (joint_rotation, joint_position, axis, mass, center_of_mass, inertia, rotor_inertia,
     gravity) = plant
    (body_moment, body_inertia, rotation, force, torque, zero, bias, mass_matrix, composite_mass,
     composite_moment, composite_inertia, scratch) = work
    forward_dynamics_into(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                          rotor_inertia, gravity, q, v, generalized_force, body_moment,
                          body_inertia, rotation, force, torque, zero, bias, mass_matrix,
                          composite_mass, composite_moment, composite_inertia, scratch,
                          derivative[n:])


@njit(cache=True, _nrt=False)
def rk3_step(t0, h, x, tau, plant, forces, has_friction, has_disturbance, work, stages):
    """One step of Drake's `RungeKutta3Integrator::DoStep` in place on x, in its order:
    x_a = x₀ + (h/2)ẋ₀ at t₀ + h/2; x_b = (x₀ + (−h)ẋ₀) + (2h)ẋ_a at t₀ + h;
    x₁ = ((x₀ + (h/6)ẋ₀) + (4·h/6)ẋ_a) + (h/6)ẋ_b."""
    x0, xs, d0, da, db, generalized_force = stages
    plant_derivative_into(t0, x, tau, plant, forces, has_friction, has_disturbance, work,
                          generalized_force, d0)
    half = h / 2
    for i in range(x.shape[0]):
        x0[i] = x[i]
        xs[i] = x[i] + half * d0[i]
    plant_derivative_into(t0 + half, xs, tau, plant, forces, has_friction, has_disturbance,
                          work, generalized_force, da)
    twice = 2 * h
    for i in range(x.shape[0]):
        xs[i] = x0[i] + (-h) * d0[i]
        xs[i] = xs[i] + twice * da[i]
    plant_derivative_into(t0 + h, xs, tau, plant, forces, has_friction, has_disturbance,
                          work, generalized_force, db)
    h6 = h / 6.0
    four_h6 = 4 * h6
    for i in range(x.shape[0]):
        x[i] = x0[i] + h6 * d0[i]
        x[i] = x[i] + four_h6 * da[i]
        x[i] = x[i] + h6 * db[i]


@njit(cache=True, _nrt=False)
def rk3_step_with_lag(t0, h, x, lagged, tau, lag, plant, forces, has_friction, has_disturbance,
                      work, stages, lag_stages):
    """`rk3_step` of the plant and a first-order lag on its torque together, as Drake's RK3 steps
    the diagram's whole continuous state (the plant's and the `FirstOrderLowPassFilter`'s, in
    the same stages and the same element-wise order): the plant is actuated by the lag's state
    `lagged` at each stage, whose derivative is Drake's (u − z)/T with u = `tau`, held.

    A second function rather than a branch in `rk3_step`: one step choosing its stages' torque
    (`lagged if lag > 0 else tau`) made every twin run measurably slower (benchmarks/bench_engine.py), and the twin's speed is
    what the studies' sizes rest on."""
    x0, xs, d0, da, db, generalized_force = stages
    z0, zs, e0, ea, eb = lag_stages
    m = lagged.shape[0]
    plant_derivative_into(t0, x, lagged, plant, forces, has_friction, has_disturbance, work,
                          generalized_force, d0)
    for i in range(m):
        e0[i] = (tau[i] - lagged[i]) / lag
    half = h / 2
    for i in range(x.shape[0]):
        x0[i] = x[i]
        xs[i] = x[i] + half * d0[i]
    for i in range(m):
        z0[i] = lagged[i]
        zs[i] = lagged[i] + half * e0[i]
    plant_derivative_into(t0 + half, xs, zs, plant, forces, has_friction, has_disturbance,
                          work, generalized_force, da)
    for i in range(m):
        ea[i] = (tau[i] - zs[i]) / lag
    twice = 2 * h
    for i in range(x.shape[0]):
        xs[i] = x0[i] + (-h) * d0[i]
        xs[i] = xs[i] + twice * da[i]
    for i in range(m):
        zs[i] = z0[i] + (-h) * e0[i]
        zs[i] = zs[i] + twice * ea[i]
    plant_derivative_into(t0 + h, xs, zs, plant, forces, has_friction, has_disturbance,
                          work, generalized_force, db)
    for i in range(m):
        eb[i] = (tau[i] - zs[i]) / lag
    h6 = h / 6.0
    four_h6 = 4 * h6
    for i in range(x.shape[0]):
        x[i] = x0[i] + h6 * d0[i]
        x[i] = x[i] + four_h6 * da[i]
        x[i] = x[i] + h6 * db[i]
    for i in range(m):
        lagged[i] = z0[i] + h6 * e0[i]
        lagged[i] = lagged[i] + four_h6 * ea[i]
        lagged[i] = lagged[i] + h6 * eb[i]


@njit(cache=True, _nrt=False)
def integrate_to_next_sample(t, x, tau, control_period, max_step, plant, forces,
                             has_friction, has_disturbance, work, stages, lag, lagged,
                             lag_stages, perturbation, seed, step):
    """Integrate x from control instant t to the next one with τ held, in Drake's fixed steps
    (`IntegrateNoFurtherThanTime`: max_step unless the next event is within 1.01·max_step, then
    the step ends on it); returns the time reached (exactly the next instant). With a lag
    (`lag` > 0 [s]) τ drives its state `lagged`, which drives the plant (`rk3_step_with_lag`).
    `perturbation` ≠ 0 (a twin′ run): after every RK3 step `perturb_state`, its counter
    `step`·1024 + the step's number since t; 0 leaves every bit as without it."""
    substep = 0
    while True:
        event = next_sample_time(t, control_period)
        target = event
        if t + max_step * STRETCH_FACTOR < event:
            target = t + max_step
        if lag > 0.0:
            rk3_step_with_lag(t, target - t, x, lagged, tau, lag, plant, forces, has_friction,
                              has_disturbance, work, stages, lag_stages)
        else:
            rk3_step(t, target - t, x, tau, plant, forces, has_friction, has_disturbance, work,
                     stages)
        if perturbation != 0.0:
            perturb_state(x, lagged, lag, perturbation, seed, step * 1024 + substep)
            substep += 1
        t = target  # Drake sets the context's time to the target, not t + h
        if target == event:
            return t


@njit(cache=True, _nrt=False)
def closed_loop(first, last, t, x, kind, gains, state, nominal_tree, times, record, reference,
                noise, resolution, max_joint_error, max_torque, control_period, max_step,
                plant_tree, forces, has_friction, has_disturbance, work, stages, delay, hold,
                lag, lagged, lag_stages, actuation, control_work, perturbation, seed):
    """Control steps first … last−1 from the state x at time t (the instant of step `first`):
    at each, the controller's compiled step, then the plant to the next instant under its τ.
    Returns (steps taken so far, time reached, ok); ok is False when step k diverged, which
    stops the run there with k + 1 recorded steps, as the Drake adapter's termination does.
    `plant_tree` is packed (`KinematicTree.packed`); the kernels below take it unpacked, once
    here rather than at every derivative (≈ 0.5 µs each).

    The drive (`run.Actuator`): over [t_k, t_{k+1}) the plant is fed τ_{k−delay} (the
    record's rows are the ring of the last held torques; `hold` before t_delay), through the
    lag's state `lagged` when `lag` > 0 [s]. `actuation` (steps, n), or (0, n) for no drive,
    gets at each t_k what the Drake run reads there before its updates: the lag's state, or the
    torque held over [t_{k−1}, t_k).

    This function and every kernel it calls are compiled without numba's reference counting
    (`_nrt=False`, which a callee that does not set it inherits): they allocate nothing, every
    array is the caller's and outlives the call, and counting the views and arguments they pass
    on cost hundreds of atomic operations a step, a large share of the twin's time. Numba refuses to compile an allocation here, so none can slip in.
    One path allocates, the torque limit's solve: `compiled.clipped_acceleration_into` sets
    its own reference counting.

    `perturbation`, `seed`: a twin′ run's round-off-level perturbation of the state after every
    RK3 step (`perturb_state`; 0: none, the run bit for bit as without it)."""
    n = x.shape[0] // 2
    plant = unpack_tree(plant_tree, n)
    for k in range(first, last):
        if actuation.shape[0] > 0:
            for i in range(n):  # element by element: a row assignment may allocate a copy
                if lag > 0.0:
                    actuation[k, i] = lagged[i]
                elif k - 1 < delay:
                    actuation[k, i] = hold[i]
                else:
                    actuation[k, i] = record[k - 1 - delay, TORQUE, i]
        if not control_step(kind, k, x, times, t, record, reference, noise, resolution, gains,
                            state, nominal_tree, max_joint_error, max_torque, control_work):
            return k + 1, t, False
        held = record[k, TORQUE]
        if delay > 0:
            held = hold if k < delay else record[k - delay, TORQUE]
        t = integrate_to_next_sample(t, x, held, control_period, max_step, plant, forces,
                                     has_friction, has_disturbance, work, stages, lag, lagged,
                                     lag_stages, perturbation, seed, k)
    return last, t, True
