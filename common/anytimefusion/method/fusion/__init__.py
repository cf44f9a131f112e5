"""Stage IV of AnytimeFusion: error-polygon fusion of camera and radar objects.

``fuse`` is the entry point for one frame, ``fuse_step`` the same with the memory of the
recent scans (``memory``); ``polar`` holds the closed-form polar-grid geometry behind the
score and ``rays`` the camera rays and the radar ray marching.
"""

from anytimefusion.method.fusion.core import (
    ErrorPolygon,
    FusionParams,
    FusionResult,
    RadarEvidence,
    ScoreKind,
    fuse,
    pair_scores,
    score_matrix,
)
from anytimefusion.method.fusion.memory import FusionMemory, MemoryParams, fuse_step
from anytimefusion.method.fusion.polar import (
    intersection_areas_m2,
    shapes_from_contours,
    shapes_from_strips,
)
from anytimefusion.method.fusion.rays import box_rays

__all__ = [
    "ErrorPolygon",
    "FusionParams",
    "FusionMemory",
    "FusionResult",
    "MemoryParams",
    "RadarEvidence",
    "ScoreKind",
    "box_rays",
    "fuse",
    "fuse_step",
    "intersection_areas_m2",
    "pair_scores",
    "score_matrix",
    "shapes_from_contours",
    "shapes_from_strips",
]
