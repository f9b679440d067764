"""The desired joint trajectory q_d(t) with analytic q̇_d and q̈_d (method §3).

The paper does not publish its reference; the default in `params.yaml` is a smooth
sinusoid per joint within the PUMA's joint limits, with an initial offset q(0) − q_d(0)
so that the reaching phase shows. A constant set-point is the second profile.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from stsmc.pipeline.interfaces import ReferenceSample

if TYPE_CHECKING:
    from stsmc.pipeline.config import ReferenceConfig


class Reference:
    """q_d(t), q̇_d(t), q̈_d(t); `t` may be a scalar or an array (then arrays are (N, 6))."""

    def __init__(self, config: ReferenceConfig):
        self.profile = config.profile
        if config.profile == "sinusoid":
            self._offset = np.asarray(config.offset, dtype=float)
            self._amplitude = np.asarray(config.amplitude, dtype=float)
            self._omega = 2.0 * np.pi * np.asarray(config.frequency, dtype=float)  # rad/s
            self._phase = np.asarray(config.phase, dtype=float)
        else:  # set-point: a sinusoid of zero amplitude around the set-point
            self._offset = np.asarray(config.setpoint, dtype=float)
            self._amplitude = np.zeros(6)
            self._omega = np.zeros(6)
            self._phase = np.zeros(6)
        self.initial_error = np.asarray(config.initial_error, dtype=float)

    def __call__(self, t: float | np.ndarray) -> ReferenceSample:
        t = np.asarray(t, dtype=float)
        angle = np.multiply.outer(t, self._omega) + self._phase
        sin, cos = np.sin(angle), np.cos(angle)
        q = self._offset + self._amplitude * sin
        v = self._amplitude * self._omega * cos
        a = -self._amplitude * self._omega**2 * sin
        return ReferenceSample(q, v, a)

    def initial_position(self) -> np.ndarray:
        """q(0) = q_d(0) + initial_error [rad]."""
        return self(0.0).q + self.initial_error

    def range(self, duration: float) -> tuple[np.ndarray, np.ndarray]:
        """Smallest and largest q_d over [0, duration], including q(0) [rad]."""
        t = np.linspace(0.0, duration, max(2, int(duration * 200) + 1))
        q = self(t).q
        q = np.vstack([q, self.initial_position()])
        return q.min(axis=0), q.max(axis=0)


@lru_cache(maxsize=1)
def urdf_joint_limits() -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper position limits [rad] of j1..j6, read from the model file."""
    from stsmc.models.model_file import MODEL_PATH

    root = ET.parse(MODEL_PATH).getroot()
    lower, upper = [], []
    for i in range(1, 7):
        joint = root.find(f"joint[@name='j{i}']")
        limit = joint.find("limit")
        lower.append(float(limit.get("lower")))
        upper.append(float(limit.get("upper")))
    return np.array(lower), np.array(upper)


def check_reference_within_limits(config: ReferenceConfig, *, duration: float, source: str) -> None:
    from stsmc.pipeline.config import ParamsError

    lower, upper = urdf_joint_limits()
    low, high = Reference(config).range(duration)
    for i in range(6):
        if low[i] < lower[i] or high[i] > upper[i]:
            raise ParamsError(
                f"{source}: reference leaves joint j{i + 1}'s limits: q_d (with initial_error) spans "
                f"[{low[i]:.3f}, {high[i]:.3f}] rad, allowed [{lower[i]:.3f}, {upper[i]:.3f}] rad"
            )
