"""The rigid-body dynamics of a serial revolute arm, compiled (numba), read off a Drake plant.

Why: the controllers evaluate their nominal model once per control step (1 kHz). Through
Drake's Python bindings that costs ≈ 9 µs a step (set the state, M, C·v, g) plus the numpy
around it, more than the plant's own integration; compiled, the whole torque
τ = M₀(q) a + C₀(q, v) v + g₀(q) is one recursive Newton–Euler pass of ≈ 1 µs, called from the
compiled control laws without going back to Python.

Nothing here is a second copy of the robot's parameters: `KinematicTree.from_plant` reads
every number (joint frames and axes, the spatial inertia of each rigid group of bodies about
its joint's frame, the reflected rotor inertia Jm·G², gravity) from a finalized Drake
`MultibodyPlant`, so the nominal model, the uncertain condition's payload and link-mass scale
all come from the same parsed URDF. tests/test_rigid_body.py checks M, C·v and g against
Drake's CalcMassMatrix, CalcBiasTerm and CalcGravityGeneralizedForces on 1 000 random states
of the nominal and of the uncertain plant (≤ 1e-12 relative).

Conventions (as `stsmc.pipeline.interfaces`): M(q) q̈ + C(q, v) v + g(q) = τ; body i's
kinematic frame is its joint's child frame M_i (M_0 = world); X_{M_{i−1} M_i}(q) =
X_{M_{i−1} F_i} · Rot(a_i, q_i), with F_i the joint's parent frame and a_i its axis.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from stsmc.models.kernel_cache import use_source_keyed_cache
from stsmc.pipeline.interfaces import DynamicsTerms

use_source_keyed_cache()  # before any @njit(cache=True) below (models/kernel_cache.py)


@dataclass(frozen=True)
class KinematicTree:
    """A serial chain of n revolute joints as arrays (the compiled kernels' input)."""

    joint_rotation: np.ndarray  # (n, 3, 3) R_{M_{i−1} F_i}: joint frame F_i in the previous body's frame [-]
    joint_position: np.ndarray  # (n, 3) p_{M_{i−1} F_i}, expressed in M_{i−1} [m]
    axis: np.ndarray  # (n, 3) unit joint axis a_i, in F_i (= in M_i) [-]
    mass: np.ndarray  # (n,) mass of the rigid group moved by joint i [kg]
    center_of_mass: np.ndarray  # (n, 3) its COM in M_i [m]
    inertia: np.ndarray  # (n, 3, 3) its rotational inertia about the COM, in M_i [kg·m²]
    rotor_inertia: np.ndarray  # (n,) reflected rotor inertia Jm·G² on M's diagonal [kg·m²]
    gravity: np.ndarray  # (3,) gravity acceleration in the world frame [m/s²]

    @property
    def num_joints(self) -> int:
        return int(self.mass.shape[0])

    def arrays(self) -> tuple[np.ndarray, ...]:
        """The fields in the kernels' argument order."""
        return (self.joint_rotation, self.joint_position, self.axis, self.mass,
                self.center_of_mass, self.inertia, self.rotor_inertia, self.gravity)

    def packed(self) -> np.ndarray:
        """All fields in one flat array (`unpack_tree` gives them back as views): one argument
        instead of eight for a compiled caller, each argument costing ≈ 0.1 µs per call."""
        return np.concatenate([np.ravel(array) for array in self.arrays()])

    @classmethod
    def from_plant(cls, plant) -> KinematicTree:
        """Read the chain off a finalized continuous `MultibodyPlant` whose joints are welds
        and one chain of single-dof revolute joints (each joint's parent rigidly attached to
        the previous joint's child, the first to the world). Welded bodies (a payload, a base
        link) join the inertia of the group they are welded to."""
        from pydrake.multibody.tree import BodyIndex, SpatialInertia

        context = plant.CreateDefaultContext()
        world = plant.world_body()
        joints = [plant.get_joint(index) for index in plant.GetJointIndices()]
        revolute = [joint for joint in joints if joint.num_velocities() > 0]
        for joint in joints:
            if joint.num_velocities() not in (0, 1) or (
                joint.num_velocities() == 1 and joint.type_name() != "revolute"
            ):
                raise ValueError(f"joint {joint.name()!r} ({joint.type_name()}): only revolute joints and welds are supported")
        if [joint.velocity_start() for joint in revolute] != list(range(len(revolute))):
            raise ValueError("the revolute joints' velocities are not in chain order")
        if plant.num_velocities() != len(revolute):
            raise ValueError("the plant has floating bodies or other velocities besides the chain")

        def carrier(body):
            """The chain body (a revolute joint's child, or the world) `body` is welded to."""
            while body.index() != world.index():
                joint = next((j for j in joints if j.child_body().index() == body.index()), None)
                if joint is None:
                    raise ValueError(f"body {body.name()!r} is not connected to the world")
                if joint.num_velocities() == 1:
                    return body
                body = joint.parent_body()
            return world

        chain_bodies = [world.index()] + [joint.child_body().index() for joint in revolute]
        n = len(revolute)
        joint_rotation, joint_position = np.empty((n, 3, 3)), np.empty((n, 3))
        axis, mass = np.empty((n, 3)), np.empty(n)
        center_of_mass, inertia = np.empty((n, 3)), np.empty((n, 3, 3))
        previous_frame = world.body_frame()
        for i, joint in enumerate(revolute):
            if carrier(joint.parent_body()).index() != chain_bodies[i]:
                raise ValueError(f"joint {joint.name()!r} does not continue the chain")
            pose = plant.CalcRelativeTransform(context, previous_frame, joint.frame_on_parent())
            joint_rotation[i], joint_position[i] = pose.rotation().matrix(), pose.translation()
            axis[i] = joint.revolute_axis()
            previous_frame = joint.frame_on_child()
            if joint.default_damping() != 0.0:
                raise ValueError(f"joint {joint.name()!r} has damping, which C·v does not include")
        for i, joint in enumerate(revolute):
            # every body rigidly carried by joint i, its inertia about M_i's origin, in M_i
            frame = joint.frame_on_child()
            total = SpatialInertia.Zero()
            for index in range(plant.num_bodies()):
                body = plant.get_body(BodyIndex(index))
                if body.index() == world.index() or carrier(body).index() != chain_bodies[i + 1]:
                    continue
                pose = plant.CalcRelativeTransform(context, frame, body.body_frame())
                body_inertia = body.default_spatial_inertia()  # about Bo, in B
                total += body_inertia.ReExpress(pose.rotation()).Shift(-pose.translation())
            mass[i] = total.get_mass()
            center_of_mass[i] = total.get_com()
            inertia[i] = total.Shift(total.get_com()).CalcRotationalInertia().CopyToFullMatrix3()
        rotor_inertia = np.zeros(n)
        for index in plant.GetJointActuatorIndices():
            actuator = plant.get_joint_actuator(index)
            rotor_inertia[actuator.joint().velocity_start()] += actuator.default_reflected_inertia()
        return cls(
            joint_rotation=joint_rotation,
            joint_position=joint_position,
            axis=axis,
            mass=mass,
            center_of_mass=center_of_mass,
            inertia=inertia,
            rotor_inertia=rotor_inertia,
            gravity=np.array(plant.gravity_field().gravity_vector(), dtype=float),
        )


# --- compiled kernels: plain functions of arrays ------------------------------------------------


@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def unpack_tree(packed, n):
    """`KinematicTree.packed()` of an n-joint chain back into its eight arrays (views)."""
    a = 9 * n  # ends of joint_rotation, joint_position, … in `packed`
    b = a + 3 * n
    c = b + 3 * n
    d = c + n
    e = d + 3 * n
    f = e + 9 * n
    g = f + n
    return (
        packed[0:a].reshape((n, 3, 3)),
        packed[a:b].reshape((n, 3)),
        packed[b:c].reshape((n, 3)),
        packed[c:d],
        packed[d:e].reshape((n, 3)),
        packed[e:f].reshape((n, 3, 3)),
        packed[f:g],
        packed[g:g + 3],
    )


@njit(cache=True)
def inverse_dynamics(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                     rotor_inertia, gravity, q, v, a, gravity_scale):
    """τ = M(q) a + C(q, v) v + gravity_scale · g(q): one recursive Newton–Euler pass (body
    frames; Luh, Walker & Paul 1980), with the reflected rotor inertia on M's diagonal.
    gravity_scale = 1 gives the full inverse dynamics, 0 leaves gravity out."""
    tau = np.empty(q.shape[0])
    inverse_dynamics_into(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                          rotor_inertia, gravity, q, v, a, gravity_scale, tau)
    return tau


@njit(cache=True)
def inverse_dynamics_into(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                          rotor_inertia, gravity, q, v, a, gravity_scale, tau):
    """`inverse_dynamics` written into `tau` (the per-step kernel's record row: no copy)."""
    n = q.shape[0]
    inverse_dynamics_work(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                          rotor_inertia, gravity, q, v, a, gravity_scale, tau,
                          np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3)))


@njit(cache=True, inline="always")
def inverse_dynamics_work(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                          rotor_inertia, gravity, q, v, a, gravity_scale, tau, rotation, force,
                          torque):
    """`inverse_dynamics_into` on caller-owned work arrays (no allocation: the twin's forward
    dynamics runs it three times per integration step). On return `rotation[i]` holds
    R_{M_{i−1} M_i}(q_i), which the composite-rigid-body pass reuses
    (`stsmc.models.forward_dynamics`). Work arrays: rotation (n, 3, 3); force (n, 3),
    m_i · a_cm,i in M_i; torque (n, 3), I_cm,i ω̇_i + ω_i × I_cm,i ω_i in M_i.

    Inlined into its callers, which saves the reference counting of its 16 array arguments per
    call (≈ 1 µs of a twin's three-stage step); numba cannot inline a call with *args, so call
    it with the arguments spelled out. Inlining does not change a bit (no fastmath)."""
    n = q.shape[0]
    # the base accelerates upwards at −g: gravity as an inertial force (one pass for both)
    w0 = w1 = w2 = 0.0  # ω of the previous body, in its frame
    wd0 = wd1 = wd2 = 0.0  # ω̇ likewise
    lin0 = -gravity_scale * gravity[0]
    lin1 = -gravity_scale * gravity[1]
    lin2 = -gravity_scale * gravity[2]
    for i in range(n):
        # R = R_{M_{i−1}F_i} · Rot(a_i, q_i), Rot by Rodrigues' formula
        k0, k1, k2 = axis[i, 0], axis[i, 1], axis[i, 2]
        c, s = np.cos(q[i]), np.sin(q[i])
        t = 1.0 - c
        r00, r01, r02 = c + t * k0 * k0, t * k0 * k1 - s * k2, t * k0 * k2 + s * k1
        r10, r11, r12 = t * k1 * k0 + s * k2, c + t * k1 * k1, t * k1 * k2 - s * k0
        r20, r21, r22 = t * k2 * k0 - s * k1, t * k2 * k1 + s * k0, c + t * k2 * k2
        R = rotation[i]
        F = joint_rotation[i]
        for row in range(3):
            R[row, 0] = F[row, 0] * r00 + F[row, 1] * r10 + F[row, 2] * r20
            R[row, 1] = F[row, 0] * r01 + F[row, 1] * r11 + F[row, 2] * r21
            R[row, 2] = F[row, 0] * r02 + F[row, 1] * r12 + F[row, 2] * r22
        p0, p1, p2 = joint_position[i, 0], joint_position[i, 1], joint_position[i, 2]
        # parent's origin acceleration carried to this origin, in the parent frame
        c0, c1, c2 = _cross(w0, w1, w2, p0, p1, p2)
        cc0, cc1, cc2 = _cross(w0, w1, w2, c0, c1, c2)
        d0, d1, d2 = _cross(wd0, wd1, wd2, p0, p1, p2)
        e0, e1, e2 = lin0 + d0 + cc0, lin1 + d1 + cc1, lin2 + d2 + cc2
        # into M_i: Rᵀ
        lin0 = R[0, 0] * e0 + R[1, 0] * e1 + R[2, 0] * e2
        lin1 = R[0, 1] * e0 + R[1, 1] * e1 + R[2, 1] * e2
        lin2 = R[0, 2] * e0 + R[1, 2] * e1 + R[2, 2] * e2
        u0 = R[0, 0] * w0 + R[1, 0] * w1 + R[2, 0] * w2  # Rᵀ ω_{i−1}
        u1 = R[0, 1] * w0 + R[1, 1] * w1 + R[2, 1] * w2
        u2 = R[0, 2] * w0 + R[1, 2] * w1 + R[2, 2] * w2
        ud0 = R[0, 0] * wd0 + R[1, 0] * wd1 + R[2, 0] * wd2  # Rᵀ ω̇_{i−1}
        ud1 = R[0, 1] * wd0 + R[1, 1] * wd1 + R[2, 1] * wd2
        ud2 = R[0, 2] * wd0 + R[1, 2] * wd1 + R[2, 2] * wd2
        # ω_i = Rᵀω_{i−1} + a_i q̇_i;  ω̇_i = Rᵀω̇_{i−1} + (Rᵀω_{i−1}) × a_i q̇_i + a_i q̈_i
        x0, x1, x2 = _cross(u0, u1, u2, k0 * v[i], k1 * v[i], k2 * v[i])
        w0, w1, w2 = u0 + k0 * v[i], u1 + k1 * v[i], u2 + k2 * v[i]
        wd0, wd1, wd2 = ud0 + x0 + k0 * a[i], ud1 + x1 + k1 * a[i], ud2 + x2 + k2 * a[i]
        # COM acceleration a_cm = a_o + ω̇ × c + ω × (ω × c)
        m0, m1, m2 = center_of_mass[i, 0], center_of_mass[i, 1], center_of_mass[i, 2]
        f0, f1, f2 = _cross(wd0, wd1, wd2, m0, m1, m2)
        g0, g1, g2 = _cross(w0, w1, w2, m0, m1, m2)
        h0, h1, h2 = _cross(w0, w1, w2, g0, g1, g2)
        force[i, 0] = mass[i] * (lin0 + f0 + h0)
        force[i, 1] = mass[i] * (lin1 + f1 + h1)
        force[i, 2] = mass[i] * (lin2 + f2 + h2)
        J = inertia[i]
        jw0 = J[0, 0] * w0 + J[0, 1] * w1 + J[0, 2] * w2
        jw1 = J[1, 0] * w0 + J[1, 1] * w1 + J[1, 2] * w2
        jw2 = J[2, 0] * w0 + J[2, 1] * w1 + J[2, 2] * w2
        y0, y1, y2 = _cross(w0, w1, w2, jw0, jw1, jw2)
        torque[i, 0] = J[0, 0] * wd0 + J[0, 1] * wd1 + J[0, 2] * wd2 + y0
        torque[i, 1] = J[1, 0] * wd0 + J[1, 1] * wd1 + J[1, 2] * wd2 + y1
        torque[i, 2] = J[2, 0] * wd0 + J[2, 1] * wd1 + J[2, 2] * wd2 + y2
    fc0 = fc1 = fc2 = 0.0  # force of the child on this body, in this body's frame
    nc0 = nc1 = nc2 = 0.0  # moment about this body's origin, likewise
    for i in range(n - 1, -1, -1):
        # f_i = F_i + f_{i+1};  n_i = N_i + c_i × F_i + n_{i+1} + p_{i+1} × f_{i+1} (all in M_i)
        m0, m1, m2 = center_of_mass[i, 0], center_of_mass[i, 1], center_of_mass[i, 2]
        r0, r1, r2 = _cross(m0, m1, m2, force[i, 0], force[i, 1], force[i, 2])
        f0, f1, f2 = force[i, 0] + fc0, force[i, 1] + fc1, force[i, 2] + fc2
        n0 = torque[i, 0] + r0 + nc0
        n1 = torque[i, 1] + r1 + nc1
        n2 = torque[i, 2] + r2 + nc2
        tau[i] = axis[i, 0] * n0 + axis[i, 1] * n1 + axis[i, 2] * n2 + rotor_inertia[i] * a[i]
        if i > 0:  # express f_i and n_i in M_{i−1}, about its origin
            R = rotation[i]
            fc0 = R[0, 0] * f0 + R[0, 1] * f1 + R[0, 2] * f2
            fc1 = R[1, 0] * f0 + R[1, 1] * f1 + R[1, 2] * f2
            fc2 = R[2, 0] * f0 + R[2, 1] * f1 + R[2, 2] * f2
            p0, p1, p2 = joint_position[i, 0], joint_position[i, 1], joint_position[i, 2]
            s0, s1, s2 = _cross(p0, p1, p2, fc0, fc1, fc2)
            nc0 = R[0, 0] * n0 + R[0, 1] * n1 + R[0, 2] * n2 + s0
            nc1 = R[1, 0] * n0 + R[1, 1] * n1 + R[1, 2] * n2 + s1
            nc2 = R[2, 0] * n0 + R[2, 1] * n1 + R[2, 2] * n2 + s2


@njit(cache=True)
def dynamics_terms(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                   rotor_inertia, gravity, q, v):
    """(M(q), C(q, v)·v, g(q)) by inverse dynamics: C·v with a = 0 and no gravity, g with
    v = a = 0, and M column by column (a = e_j, v = 0, no gravity)."""
    n = q.shape[0]
    zero = np.zeros(n)
    coriolis = inverse_dynamics(joint_rotation, joint_position, axis, mass, center_of_mass,
                                inertia, rotor_inertia, gravity, q, v, zero, 0.0)
    gravity_torque = inverse_dynamics(joint_rotation, joint_position, axis, mass, center_of_mass,
                                      inertia, rotor_inertia, gravity, q, zero, zero, 1.0)
    mass_matrix = np.empty((n, n))
    unit = np.zeros(n)
    for j in range(n):
        unit[j] = 1.0
        mass_matrix[:, j] = inverse_dynamics(joint_rotation, joint_position, axis, mass,
                                             center_of_mass, inertia, rotor_inertia, gravity,
                                             q, zero, unit, 0.0)
        unit[j] = 0.0
    for i in range(n):  # symmetric by construction up to round-off: make it exactly so
        for j in range(i):
            mass_matrix[i, j] = mass_matrix[j, i] = 0.5 * (mass_matrix[i, j] + mass_matrix[j, i])
    return mass_matrix, coriolis, gravity_torque


@njit(cache=True)
def dynamics_terms_batch(joint_rotation, joint_position, axis, mass, center_of_mass, inertia,
                         rotor_inertia, gravity, q, v):
    """`dynamics_terms` at every row of q, v (N, n): (M (N, n, n), C·v (N, n), g (N, n))."""
    count, n = q.shape
    mass_matrices = np.empty((count, n, n))
    coriolis = np.empty((count, n))
    gravity_torques = np.empty((count, n))
    for k in range(count):
        mass_matrices[k], coriolis[k], gravity_torques[k] = dynamics_terms(
            joint_rotation, joint_position, axis, mass, center_of_mass, inertia, rotor_inertia,
            gravity, q[k], v[k])
    return mass_matrices, coriolis, gravity_torques


class CompiledDynamics:
    """`stsmc.pipeline.interfaces.DynamicsModel` on a `KinematicTree`: M, C·v and g by the
    compiled kernels; `tree_arrays` is what compiled control laws pass to `inverse_dynamics`."""

    def __init__(self, tree: KinematicTree) -> None:
        self.tree = tree
        self.num_joints = tree.num_joints
        self.tree_arrays = tree.arrays()
        self.packed_tree = tree.packed()

    @classmethod
    def from_plant(cls, plant) -> CompiledDynamics:
        return cls(KinematicTree.from_plant(plant))

    def terms(self, q: np.ndarray, v: np.ndarray) -> DynamicsTerms:
        return DynamicsTerms(*dynamics_terms(*self.tree_arrays, _vector(q), _vector(v)))

    def terms_batch(self, q: np.ndarray, v: np.ndarray) -> DynamicsTerms:
        """The terms at every row of q, v (N, n): arrays (N, n, n), (N, n), (N, n)."""
        q, v = np.ascontiguousarray(q, dtype=float), np.ascontiguousarray(v, dtype=float)
        return DynamicsTerms(*dynamics_terms_batch(*self.tree_arrays, q, v))

    def inverse_dynamics(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """τ = M(q) a + C(q, v) v + g(q) [N·m]."""
        return inverse_dynamics(*self.tree_arrays, _vector(q), _vector(v), _vector(a), 1.0)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        mass_matrix, coriolis, gravity = self.terms(q, v)
        return np.linalg.solve(mass_matrix, np.asarray(tau, dtype=float) - coriolis - gravity)


def _vector(x) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float)
