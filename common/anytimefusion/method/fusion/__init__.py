"""Stage IV of AnytimeFusion: error-polygon fusion of camera and radar objects.

``fuse`` is the entry point; ``polar`` holds the closed-form polar-grid geometry behind the
score and ``rays`` the camera rays and the radar ray marching.
"""

from anytimefusion.method.fusion.core import (
    UNKNOWN_CLASS,
    ErrorPolygon,
    FusionParams,
    FusionResult,
    ScoreKind,
    fuse,
    hungarian_max,
    pair_scores,
    score_matrix,
)
from anytimefusion.method.fusion.polar import (
    PolarShapes,
    candidate_pairs,
    intersection_areas_m2,
    shapes_from_contours,
    shapes_from_strips,
)
from anytimefusion.method.fusion.rays import BoxRays, RadarRayHits, box_rays, march_radar

__all__ = [
    "UNKNOWN_CLASS",
    "BoxRays",
    "ErrorPolygon",
    "FusionParams",
    "FusionResult",
    "PolarShapes",
    "RadarRayHits",
    "ScoreKind",
    "box_rays",
    "candidate_pairs",
    "fuse",
    "hungarian_max",
    "intersection_areas_m2",
    "march_radar",
    "pair_scores",
    "score_matrix",
    "shapes_from_contours",
    "shapes_from_strips",
]
