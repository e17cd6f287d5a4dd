# Type stub of meshgrad.metrics; docs/python.md.
from typing import Literal, overload

import numpy as np
import numpy.typing as npt

F64 = npt.NDArray[np.float64]

def average_vertex_distance(V: npt.ArrayLike, V2: npt.ArrayLike, subset: npt.ArrayLike | None = None) -> float:
    """E_avd: mean over vertices (or over subset) of |V_i - V2_i|, in the positions' units."""

def spatial_edge_difference(V: npt.ArrayLike, V2: npt.ArrayLike, F: npt.ArrayLike) -> tuple[float, F64]:
    """E_sed (paper eq. 7-8): (mean, per-vertex sigma (#V,)); dimensionless, weights from V."""

@overload
def rigid_align(X: npt.ArrayLike, Y: npt.ArrayLike, subset: npt.ArrayLike | None = None,
                with_scale: Literal[False] = False) -> tuple[F64, F64]:
    """Kabsch/Umeyama: R (3, 3), t (3,) [, s with with_scale=True] minimising |s R X_i + t - Y_i|^2
    over subset (None = all); rows map as X @ R.T * s + t."""
@overload
def rigid_align(X: npt.ArrayLike, Y: npt.ArrayLike, subset: npt.ArrayLike | None = None, *,
                with_scale: Literal[True]) -> tuple[F64, F64, float]: ...
def align_to(X: npt.ArrayLike, Y: npt.ArrayLike, subset: npt.ArrayLike | None = None,
             with_scale: bool = False) -> F64:
    """X moved onto Y by rigid_align (the alignment of `meshgrad eval`'s authors' protocol)."""
