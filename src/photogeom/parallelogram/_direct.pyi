"""Types of the compiled kernel src/photogeom/parallelogram/_direct.c (see its header comment)."""

from typing import Any

OUT_STATISTIC: int
OUT_P_VALUE: int
OUT_ACCEPTED: int
OUT_IMPOSED: int
OUT_DISTANCES: int
OUT_MODEL: int
OUT_RATIO: int
OUT_ANGLE_DEG: int
OUT_ROTATION: int
OUT_CENTRE: int
OUT_SCALE: int
OUT_OPK_DEG: int
N_OUT: int
CODE_OK: int
CODE_NOT_FINITE: int
CODE_QUADRILATERAL: int
CODE_FLAT_ANGLE: int
CODE_IMPOSE: int
CODE_STEP1: int
CODE_STEP2: int

def solve(
    xy: Any,
    c: Any,
    sigma: Any,
    obj: Any | None,
    obj_stride: int,
    validate_only: bool,
    test: bool,
    impose: bool,
    alpha: float,
    collinear_tolerance: float,
    out: Any,
    codes: Any,
    adjusted: Any | None,
    /,
) -> None: ...
