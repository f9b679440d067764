"""The PUMA 560 as a Drake MultibodyPlant: model file, plant variations, dynamics, kinematics.

Everything else in stsmc gets the robot from here:

- `add_puma_to_builder` / `build_plant` / `add_puma` parse `puma560.urdf` (Corke &
  Armstrong-Hélouvry's parameters as Corke's Robotics Toolbox ships them, see the URDF and
  README.md beside this file) and apply a `PlantVariation` (payload, link-mass scale) for the
  true plant of the uncertain condition. The file is read (and a link-mass scale applied to
  it) once per process (`model_urdf_text`); each plant is still parsed from that text.
- `DrakeDynamics` is the `stsmc.pipeline.interfaces.DynamicsModel` on its own plant/context
  (the controller's nominal model M₀, C₀, g₀, or a true-plant model for computing λ).
- `paper_wrist_position` is the paper's forward kinematics (eq. 32–34) used by the metrics.
- `link_side_viscous_friction` / `link_side_coulomb_friction` turn the toolbox's motor-side
  friction into the link-side values method §2 asks for.

Parsing is strict (`Parser.SetStrictParsing`): a Drake warning, such as the one Drake gives
when it replaces a physically invalid inertia by another value, is an error here.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex, RotationalInertia, SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from stsmc.models.model_file import MODEL_PATH
from stsmc.pipeline.interfaces import DynamicsTerms

MODEL_INSTANCE_NAME = "puma560"
NUM_JOINTS = 6
JOINT_NAMES = ("j1", "j2", "j3", "j4", "j5", "j6")
LINK_NAMES = ("link_1", "link_2", "link_3", "link_4", "link_5", "link_6")
# The wrist centre (axes 4, 5, 6 meet; origin of DH frames 4, 5, 6) is link_5's origin.
WRIST_CENTER_BODY = "link_5"
# Link 6's URDF frame is DH frame 6 (d6 = a6 = alpha6 = 0): the flange frame for payloads.
FLANGE_BODY = "link_6"
GRAVITY = 9.81  # [m/s²] along −z, Drake's default and the toolbox's value

SOURCE = (
    "P. Corke and B. Armstrong-Hélouvry, 'A search for consensus among model parameters "
    "reported for the PUMA 560 robot', Proc. IEEE ICRA 1994, pp. 1608-1613, as shipped in "
    "Peter Corke's Robotics Toolbox as Puma560 (MATLAB mdl_puma560.m, params of 8/95; "
    "Python roboticstoolbox.models.DH.Puma560); joint limits from Wang & Chen, "
    "IEEE Trans. RA 7(4) 1991."
)

# --- The toolbox's numbers that are not only inside the URDF (standard DH, SI units) -------
DH_D = (0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0)  # [m]
DH_A = (0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0)  # [m]
DH_ALPHA = (math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0)  # [rad]
MOTOR_INERTIA = (200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6)  # Jm, motor side [kg·m²]
GEAR_RATIO = (-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686)  # G, signed [-]
MOTOR_VISCOUS_FRICTION = (1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6)  # B [N·m·s/rad]
# Tc = (Tc⁺, Tc⁻): motor Coulomb friction for positive / negative motor velocity [N·m].
MOTOR_COULOMB_FRICTION = (
    (0.395, -0.435),
    (0.126, -0.071),
    (0.132, -0.105),
    (11.2e-3, -16.9e-3),
    (9.26e-3, -14.5e-3),
    (3.96e-3, -10.5e-3),
)
JOINT_LIMITS_DEG = ((-160, 160), (-45, 225), (-225, 45), (-110, 170), (-100, 100), (-266, 266))

# The two inertia fixes in the URDF (method §1); moments about the COM in DH frame i [kg·m²].
INERTIA_FIXES = (
    {
        "link": "link_1",
        "toolbox": {"mass": 0.0, "inertia": (0.0, 0.35, 0.0)},
        "used": {"mass": 1e-3, "inertia": (0.175, 0.35, 0.175)},
        "why": "Drake drops the inertia of a zero-mass body and rejects Ixx = Izz = 0 with "
        "Iyy = 0.35; 1e-3 kg on the joint-1 axis and Ixx = Izz = Iyy/2 (least equal pair "
        "with Ixx + Izz >= Iyy). Only Iyy (about the joint-1 axis) enters M(q).",
    },
    {
        "link": "link_3",
        "toolbox": {"mass": 4.8, "inertia": (0.066, 0.086, 0.0125)},
        "used": {"mass": 4.8, "inertia": (0.066, 0.086, 0.020)},
        "why": "Ixx + Izz = 0.0785 < Iyy = 0.086 breaks the triangle inequality; Izz, the "
        "smallest moment, raised to 0.020, the least value that satisfies it. Link 3 moves "
        "with joints 1-3 only and z3 is perpendicular to the joint-2/3 axes, so only M11 "
        "changes, by 0.0075·(z0·z3)² <= 0.0075 kg·m² (<= 0.32 % of M11).",
    },
)

@dataclass(frozen=True)
class PlantVariation:
    """How a (true) plant differs from the nominal PUMA 560. Defaults = nominal."""

    payload_mass: float = 0.0  # point-ish mass rigidly fixed to the link-6 (flange) frame [kg]
    payload_com: tuple[float, float, float] = (0.0, 0.0, 0.0)  # payload COM in link-6 frame [m]
    # Principal moments about the payload COM, along link-6 axes [kg·m²]; (0, 0, 0) = a point
    # mass. Always given by the parameter file (conditions.*.payload_inertia), so a log's
    # metadata specifies its true plant completely.
    payload_inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)
    link_mass_scale: float = 1.0  # multiplies masses and inertias of links 2–6 (error Δ) [-]

    def __post_init__(self) -> None:
        if not (self.payload_mass >= 0.0 and math.isfinite(self.payload_mass)):
            raise ValueError(f"payload_mass must be finite and >= 0, got {self.payload_mass}")
        if not (self.link_mass_scale > 0.0 and math.isfinite(self.link_mass_scale)):
            raise ValueError(f"link_mass_scale must be finite and > 0, got {self.link_mass_scale}")
        if len(self.payload_com) != 3:
            raise ValueError("payload_com must have 3 components (x, y, z) [m]")
        moments = sorted(self.payload_inertia)
        if len(moments) != 3 or moments[0] < 0.0 or moments[0] + moments[1] < moments[2]:
            raise ValueError(
                f"payload_inertia {self.payload_inertia} is not a valid set of principal "
                "moments (needs 3 non-negative values satisfying the triangle inequality)"
            )

    @property
    def is_nominal(self) -> bool:
        return self.payload_mass == 0.0 and self.link_mass_scale == 1.0


@lru_cache(maxsize=8)  # a sweep's scenarios each have their own scale: only the last few kept
def model_urdf_text(link_mass_scale: float = 1.0) -> str:
    """The model file's URDF, read once per process; with a link-mass scale ≠ 1, with the
    mass and inertia of links 2–6 multiplied by it (`_scaled_urdf_text`, once per scale)."""
    if link_mass_scale == 1.0:
        return MODEL_PATH.read_text(encoding="utf-8")
    return _scaled_urdf_text(link_mass_scale)


def _scaled_urdf_text(scale: float) -> str:
    """The URDF with the mass and inertia of links 2–6 multiplied by `scale`."""
    ET.register_namespace("drake", "http://drake.mit.edu")
    root = ET.fromstring(model_urdf_text())
    for link in root.iter("link"):
        if link.get("name") not in LINK_NAMES[1:]:
            continue
        inertial = link.find("inertial")
        mass = inertial.find("mass")
        mass.set("value", repr(float(mass.get("value")) * scale))
        inertia = inertial.find("inertia")
        for key in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            inertia.set(key, repr(float(inertia.get(key)) * scale))
    return ET.tostring(root, encoding="unicode")


def _payload_spatial_inertia(variation: PlantVariation) -> SpatialInertia:
    """Payload spatial inertia about its own origin (= its COM), in its own frame."""
    mass = variation.payload_mass
    ixx, iyy, izz = variation.payload_inertia
    return SpatialInertia.MakeFromCentralInertia(
        mass, np.zeros(3), RotationalInertia(ixx, iyy, izz)
    )


def add_puma(
    plant: MultibodyPlant, *, variation: PlantVariation | None = None
) -> ModelInstanceIndex:
    """Parse the PUMA 560 into a not-yet-finalized `plant` and apply `variation`.

    Strict parsing: any Drake parser warning (e.g. an inertia Drake would rewrite) raises."""
    variation = variation or PlantVariation()
    parser = Parser(plant)
    parser.SetStrictParsing()
    # the text read (and scaled) once per process; Drake parses it into each plant
    (model,) = parser.AddModelsFromString(model_urdf_text(variation.link_mass_scale), "urdf")
    if variation.payload_mass > 0.0:
        payload = plant.AddRigidBody("payload", model, _payload_spatial_inertia(variation))
        plant.WeldFrames(
            plant.GetBodyByName(FLANGE_BODY, model).body_frame(),
            payload.body_frame(),
            RigidTransform(np.asarray(variation.payload_com, dtype=float)),
        )
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -GRAVITY])
    return model


def _set_effort_limit(plant: MultibodyPlant, effort_limit: float | None) -> None:
    # Drake clamps actuation to this limit (also on a continuous plant); None = no limit.
    if effort_limit is not None:
        for index in plant.GetJointActuatorIndices():
            plant.get_joint_actuator(index).set_effort_limit(float(effort_limit))


def add_puma_to_builder(
    builder: DiagramBuilder,
    *,
    variation: PlantVariation | None = None,
    time_step: float = 0.0,
    effort_limit: float | None = None,
) -> tuple[MultibodyPlant, ModelInstanceIndex]:
    """Add a finalized PUMA 560 plant (with a SceneGraph for its visual geometry) to `builder`.

    time_step [s]: 0 = continuous plant (integrated by the Simulator's integrator).
    effort_limit [N·m]: optional symmetric torque limit Drake applies to the actuation input."""
    plant, _scene_graph = AddMultibodyPlantSceneGraph(builder, time_step)
    model = add_puma(plant, variation=variation)
    _set_effort_limit(plant, effort_limit)
    plant.Finalize()
    return plant, model


def build_plant(
    *,
    variation: PlantVariation | None = None,
    time_step: float = 0.0,
    effort_limit: float | None = None,
) -> MultibodyPlant:
    """A standalone finalized PUMA 560 plant (no SceneGraph), e.g. for model computations."""
    plant = MultibodyPlant(time_step)
    add_puma(plant, variation=variation)
    _set_effort_limit(plant, effort_limit)
    plant.Finalize()
    return plant


class DrakeDynamics:
    """`DynamicsModel` of the PUMA 560 on its own Drake plant and context.

    M(q) q̈ + C(q, v) v + g(q) = τ, with M including the reflected rotor inertia Jm G²,
    C(q, v) v = Drake's CalcBiasTerm, g(q) = −Drake's CalcGravityGeneralizedForces."""

    num_joints: int = NUM_JOINTS

    def __init__(self, variation: PlantVariation | None = None) -> None:
        self.variation = variation or PlantVariation()
        self.plant = build_plant(variation=self.variation)
        self.context = self.plant.CreateDefaultContext()
        self._state = np.zeros(2 * NUM_JOINTS)
        self._wrist_body = self.plant.GetBodyByName(WRIST_CENTER_BODY)
        # bound once: `terms` runs every control step, where each lookup costs ~0.1 µs
        self._set_state = self.plant.SetPositionsAndVelocities
        self._calc_mass_matrix = self.plant.CalcMassMatrix
        self._calc_bias = self.plant.CalcBiasTerm
        self._calc_gravity_force = self.plant.CalcGravityGeneralizedForces

    # --- hot path: once per control step -----------------------------------------------------
    def terms(self, q: np.ndarray, v: np.ndarray) -> DynamicsTerms:
        state = self._state
        state[:NUM_JOINTS] = q
        state[NUM_JOINTS:] = v
        context = self.context
        self._set_state(context, state)
        gravity = self._calc_gravity_force(context)
        np.negative(gravity, out=gravity)  # g = −τ_g, in place: the array is a fresh copy
        return DynamicsTerms(self._calc_mass_matrix(context), self._calc_bias(context), gravity)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        mass_matrix, coriolis, gravity = self.terms(q, v)
        return np.linalg.solve(mass_matrix, np.asarray(tau, dtype=float) - coriolis - gravity)

    # --- convenience -------------------------------------------------------------------------
    def _set_positions(self, q: np.ndarray) -> None:
        self.plant.SetPositions(self.context, np.asarray(q, dtype=float))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q) incl. reflected rotor inertia [kg·m²], (6, 6)."""
        self._set_positions(q)
        return self.plant.CalcMassMatrix(self.context)

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N·m]: the torque that holds the arm still against gravity."""
        self._set_positions(q)
        return -self.plant.CalcGravityGeneralizedForces(self.context)

    def coriolis(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v)·v [N·m]."""
        return self.terms(q, v).coriolis

    def rotor_inertias(self) -> np.ndarray:
        """Reflected rotor inertia Jm G² per joint [kg·m²]."""
        return np.array(
            [
                self.plant.get_joint_actuator(i).default_reflected_inertia()
                for i in self.plant.GetJointActuatorIndices()
            ]
        )

    def gear_ratios(self) -> np.ndarray:
        """|G| per joint [-] as Drake holds them."""
        return np.array(
            [
                self.plant.get_joint_actuator(i).default_gear_ratio()
                for i in self.plant.GetJointActuatorIndices()
            ]
        )

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) joint position limits [rad]."""
        return self.plant.GetPositionLowerLimits(), self.plant.GetPositionUpperLimits()

    def link_masses(self) -> np.ndarray:
        """Masses of link_1..link_6 as parsed [kg] (link_1 = 1e-3, see INERTIA_FIXES)."""
        return np.array([self.plant.GetBodyByName(name).default_mass() for name in LINK_NAMES])

    def payload_mass(self) -> float:
        """Payload mass [kg] (0 when there is none)."""
        return self.variation.payload_mass

    def wrist_center_position(self, q: np.ndarray) -> np.ndarray:
        """Drake FK of the wrist centre in the world (= DH base) frame [m], (3,).

        This is the point the paper's eq. 32–34 compute, in the toolbox's joint convention;
        see `paper_wrist_position` for how the two relate."""
        self._set_positions(q)
        return self.plant.EvalBodyPoseInWorld(self.context, self._wrist_body).translation().copy()


# --- The paper's forward kinematics (eq. 32–34) --------------------------------------------
# The paper's lengths: a2 = 0.4318, a3 = 0.0203 (as the toolbox), but d3 = 0.1491 and
# d4 = 0.4331 where the toolbox has 0.15005 and 0.4318. 0.1491 / 0.4331 are the PUMA 560
# table widely reproduced from Lee / Fu, Gonzalez & Lee (1987) (d2 = 149.09 mm, d4 = 433.07 mm;
# Armstrong, Khatib & Burdick 1986 also give d4 = 0.4331). The point is the wrist centre.
# Eq. 33 prints 0.4312 for the a2 term where eq. 32 and the arm have 0.4318: erratum, 0.4318
# used (method §5).
PAPER_A2 = 0.4318  # [m] (eq. 33's 0.4312 corrected)
PAPER_A3 = 0.0203  # [m]
PAPER_D3 = 0.1491  # [m]
PAPER_D4 = 0.4331  # [m]


def paper_wrist_position(q: np.ndarray) -> np.ndarray:
    """Wrist-centre position from the paper's eq. 32–34 [m]; q (6,) or (N, 6) → (3,) or (N, 3).

    Only q1..q3 enter. Relation to the toolbox/Drake arm (derived and tested in
    tests/test_model.py): the paper's formula is the toolbox's wrist centre with the signs of
    d3 and d4 reversed, i.e. p_paper(q) = Rx(π) · p_toolbox(−q1, −q2, −q3) with the paper's
    lengths; a mirror-image DH convention (Lee's twists, the negatives of Paul's/Corke's)
    seen from a base frame turned upside down."""
    q = np.asarray(q, dtype=float)
    q1, q2, q3 = q[..., 0], q[..., 1], q[..., 2]
    c1, s1 = np.cos(q1), np.sin(q1)
    c2, s2 = np.cos(q2), np.sin(q2)
    c23, s23 = np.cos(q2 + q3), np.sin(q2 + q3)
    reach = PAPER_D4 * s23 + PAPER_A3 * c23 + PAPER_A2 * c2  # in the arm's vertical plane
    px = reach * c1 - PAPER_D3 * s1  # eq. 32
    py = reach * s1 + PAPER_D3 * c1  # eq. 33 (0.4312 → 0.4318)
    pz = -PAPER_D4 * c23 + PAPER_A3 * s23 + PAPER_A2 * s2  # eq. 34
    return np.stack([px, py, pz], axis=-1)


# The paper's joint convention (Lee's mirror-image DH twists) against the toolbox's: q1..q3 have
# the opposite sign, the wrist joints do not enter eq. 32–34.
PAPER_JOINT_SIGNS = (-1.0, -1.0, -1.0, 1.0, 1.0, 1.0)


def output_position(q: np.ndarray) -> np.ndarray:
    """The paper's output position (eq. 32–34, 0.4318 erratum) of OUR arm at joint angles q
    (toolbox/Drake convention) [m]; q (6,) or (N, 6) → (3,) or (N, 3).

    Eq. 32–34 are written for the paper's joint convention, so they are evaluated at q converted
    to it: then p = Rx(π)·(Drake's wrist centre) up to the two parameter sets' length difference
    (d3 0.15005 vs 0.1491, d4 0.4318 vs 0.4331: a constant 1.61 mm offset), and e_p (eq. 35) is
    the real wrist-centre error. Fed our angles directly, eq. 32–34 would give the wrist of a
    mirrored pose, whose distances are 2–2.5× smaller than the arm's."""
    q = np.asarray(q, dtype=float)
    return paper_wrist_position(q * np.asarray(PAPER_JOINT_SIGNS))


# --- Link-side friction from the toolbox's motor-side values (method §2) -----------------------
def link_side_viscous_friction() -> np.ndarray:
    """B·G² per joint [N·m·s/rad] (≈ 5.8, 9.5, 4.0, 0.41, 0.43, 0.22).

    The toolbox's Link.friction applies B at the motor: τ_link = −|G|·(B·|G|·q̇ + Tc)."""
    return np.array(MOTOR_VISCOUS_FRICTION) * np.array(GEAR_RATIO) ** 2


def link_side_coulomb_friction() -> np.ndarray:
    """Tc⁺·|G| per joint [N·m] (≈ 24.7, 13.6, 7.1, 0.85, 0.67, 0.30).

    method §2's friction model F_c·smooth_sign(q̇) is symmetric, so one magnitude per joint is
    needed. Tc⁺ (the toolbox's value for positive velocity) is used because it is the value
    method §2 quotes (≈ 25, 14, 7, 0.85, 0.67, 0.30). The mean of |Tc⁺| and |Tc⁻| would give
    26.0, 10.6, 6.4, 1.07, 0.85, 0.55 (−22 % .. +83 % per joint); the toolbox's asymmetry is
    a measurement detail that a symmetric friction model cannot represent anyway."""
    tc_plus = np.array([pair[0] for pair in MOTOR_COULOMB_FRICTION])
    return tc_plus * np.abs(np.array(GEAR_RATIO))


def joint_limits_rad() -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) joint limits [rad] from the toolbox's qlim, without building a plant."""
    limits = np.radians(np.array(JOINT_LIMITS_DEG, dtype=float))
    return limits[:, 0], limits[:, 1]


def reflected_rotor_inertias() -> np.ndarray:
    """Jm·G² per joint [kg·m²] from the toolbox constants (what Drake adds to M's diagonal)."""
    return np.array(MOTOR_INERTIA) * np.array(GEAR_RATIO) ** 2


__all__ = [
    "DH_A",
    "DH_ALPHA",
    "DH_D",
    "GEAR_RATIO",
    "GRAVITY",
    "INERTIA_FIXES",
    "JOINT_LIMITS_DEG",
    "JOINT_NAMES",
    "LINK_NAMES",
    "MODEL_PATH",
    "MOTOR_COULOMB_FRICTION",
    "MOTOR_INERTIA",
    "MOTOR_VISCOUS_FRICTION",
    "NUM_JOINTS",
    "SOURCE",
    "DrakeDynamics",
    "PlantVariation",
    "add_puma",
    "add_puma_to_builder",
    "build_plant",
    "joint_limits_rad",
    "link_side_coulomb_friction",
    "link_side_viscous_friction",
    "model_urdf_text",
    "paper_wrist_position",
    "output_position",
    "PAPER_JOINT_SIGNS",
    "reflected_rotor_inertias",
]
