"""meshgrad from Python: the deformation representation (DR) of face meshes, trained
disentangling models (Jiang et al., CVPR 2019) and their metrics, on numpy arrays.

    import meshgrad
    V, F = meshgrad.read_mesh("data/ict-face/neutral.obj")
    dr = meshgrad.DrReference(V, F).encode(V2)      # (#V, 9)

Geometry is float64 (#V, 3), faces int32 (#F, 3), 0-based; batched calls take a leading axis.
Errors are meshgrad.Error (a RuntimeError) and meshgrad.UsageError (a ValueError) with the
messages of the C++ library. See docs/python.md.
"""
from ._meshgrad import (  # noqa: F401
    DrReference,
    Error,
    TrainedModel,
    UsageError,
    __version__,
    read_mesh,
    write_mesh,
)
from . import metrics  # noqa: F401

__all__ = ["DrReference", "Error", "TrainedModel", "UsageError", "read_mesh", "write_mesh", "metrics", "__version__"]
