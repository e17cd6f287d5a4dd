# Type stub of the package meshgrad (the extension module meshgrad._meshgrad); docs/python.md.
from typing import Any, TypedDict

import numpy as np
import numpy.typing as npt

from . import metrics as metrics

__version__: str

ArrayLike = npt.ArrayLike
F64 = npt.NDArray[np.float64]
F32 = npt.NDArray[np.float32]
I32 = npt.NDArray[np.int32]

class Error(RuntimeError):
    """A meshgrad runtime error (a bad file, a defective mesh, a failed solve); a RuntimeError."""

class UsageError(ValueError):
    """A wrong argument (shape, dtype, range); a ValueError. Messages name what was expected."""

def read_mesh(path: str, validate: bool = True) -> tuple[F64, I32]:
    """Reads an .obj, .off or .ply triangle mesh: V float64 (#V, 3), F int32 (#F, 3), 0-based.
    validate=True also checks finite coordinates, index ranges, zero-area and non-manifold faces.
    Raises Error naming the file and the first offending element."""

def write_mesh(path: str, V: ArrayLike, F: ArrayLike) -> None:
    """Writes V (#V, 3) and F (#F, 3) by the extension of path (.obj, .off, .ply), atomically.
    Raises UsageError on a bad shape or dtype, Error on an unknown extension."""

class DrReference:
    """The deformation representation (DR, docs/dr.md) relative to a reference mesh (V, F).
    Rings, cotangent weights and 3x3 inverses are computed here; the Laplacian used by decode is
    factored once, at the first decode."""

    def __init__(self, V: ArrayLike, F: ArrayLike, normal_term: bool = True) -> None: ...
    def encode(self, V: ArrayLike) -> F64:
        """(#V, 3) -> (#V, 9) float64 DR, or batched (B, #V, 3) -> (B, #V, 9); as `meshgrad dr encode`."""
    def decode(self, dr: ArrayLike, iterations: int = 2, tolerance: float = 1e-7) -> F64:
        """(#V, 9) -> (#V, 3) with the reference's centroid, or batched (B, #V, 9) -> (B, #V, 3);
        iterations = refinement steps (0..100, 0 = plain solve); as `meshgrad dr decode`."""
    @property
    def V(self) -> F64:
        """The reference positions (#V, 3), read-only view."""
    @property
    def F(self) -> I32:
        """The reference faces (#F, 3), read-only view."""
    @property
    def n_vertices(self) -> int:
        """Number of vertices #V."""
    @property
    def normal_term(self) -> bool:
        """Whether the normal term of docs/dr.md is on."""

class InterpolationCell(TypedDict):
    i: int
    j: int
    t_id: float
    t_exp: float
    V: F64

class TrainedModel:
    """A trained run directory (`meshgrad train --out RUN`) opened for use; meshes in millimetres,
    float64 (#V, 3) with the run's topology; codes float32 z_id (latent_id,), z_exp (latent_exp,)."""

    def __init__(self, run_dir: str, checkpoint: str = "") -> None: ...
    def encode(self, V: ArrayLike) -> tuple[F32, F32]:
        """The encoders' mu (as `meshgrad encode`): (#V, 3) -> (latent_id,), (latent_exp,);
        batched (B, #V, 3) -> (B, latent_id), (B, latent_exp)."""
    def decode(self, z_id: ArrayLike, z_exp: ArrayLike) -> F64:
        """Codes -> mesh (#V, 3) through the fusion network and DR decode; batched (B, k) -> (B, #V, 3)."""
    def decode_identity(self, z_id: ArrayLike, z_exp: ArrayLike) -> F64:
        """The identity mesh M_id (identity decoder alone)."""
    def decode_expression(self, z_id: ArrayLike, z_exp: ArrayLike) -> F64:
        """The expression mesh M_exp (expression decoder alone)."""
    def transfer(self, source_V: ArrayLike, target_V: ArrayLike) -> F64:
        """Expression of source_V on the identity of target_V (paper §5.1), (#V, 3)."""
    def interpolate(self, A: ArrayLike, B: ArrayLike, step: float = 0.25) -> list[InterpolationCell]:
        """z_id and z_exp interpolated separately from A (t = 0) to B (t = 1) (paper §5.2)."""
    @property
    def reference(self) -> F64:
        """The run's reference positions (#V, 3)."""
    @property
    def faces(self) -> I32:
        """The run's faces (#F, 3)."""
    @property
    def n_vertices(self) -> int: ...
    @property
    def latent_id(self) -> int: ...
    @property
    def latent_exp(self) -> int: ...
    @property
    def config(self) -> dict[str, Any]:
        """The run's resolved configuration (RUN/config.json)."""
