"""Shared by the Python tests (ctest "python: ..."): the CLI, the source tree, the ICT face."""
import os
import pathlib
import subprocess

import numpy as np
import pytest

SOURCE = pathlib.Path(os.environ.get("MESHGRAD_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[2]))
CLI = os.environ.get("MESHGRAD_CLI", str(SOURCE / "build" / "bin" / "meshgrad"))
NEUTRAL = SOURCE / "data" / "ict-face" / "neutral.obj"


def cli(*args, ok=True):
    """Runs the meshgrad binary; returns the CompletedProcess (asserts exit 0 when ok)."""
    r = subprocess.run([CLI, *map(str, args)], capture_output=True, text=True)
    if ok:
        assert r.returncode == 0, f"meshgrad {' '.join(map(str, args))}: exit {r.returncode}\n{r.stderr}"
    return r


def diameter(V):
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def rotation(axis, angle):
    """Rodrigues: the rotation by angle (rad) about axis."""
    w = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def deformed(V):
    """A smooth non-rigid deformation of V (a bulge and a shear, a few % of the diameter)."""
    d = diameter(V)
    c = V.mean(axis=0)
    u = (V - c) / d
    out = V.copy()
    out[:, 2] += 0.04 * d * np.exp(-8 * (u[:, 0] ** 2 + u[:, 1] ** 2))
    out[:, 0] += 0.03 * d * u[:, 1] ** 2
    out[:, 1] *= 1 + 0.1 * u[:, 0]
    return out


@pytest.fixture(scope="session")
def ict():
    import meshgrad
    return meshgrad.read_mesh(str(NEUTRAL))
