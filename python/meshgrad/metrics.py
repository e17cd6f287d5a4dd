"""E_avd, E_sed and the Kabsch alignment used by `meshgrad eval` (paper §4.2), on numpy arrays."""
from ._meshgrad import metrics as _m

average_vertex_distance = _m.average_vertex_distance
spatial_edge_difference = _m.spatial_edge_difference
rigid_align = _m.rigid_align
align_to = _m.align_to

__all__ = ["average_vertex_distance", "spatial_edge_difference", "rigid_align", "align_to"]
