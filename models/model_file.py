"""Where the PUMA 560's model file is: `puma560.urdf` beside this module. Drake-free, so that
what reads the file's text alone (the joint limits a parameter file is checked against, the
replay's meshes) does not load Drake with `puma560`."""

from __future__ import annotations

from pathlib import Path

MODEL_PATH = Path(__file__).resolve().with_name("puma560.urdf")
