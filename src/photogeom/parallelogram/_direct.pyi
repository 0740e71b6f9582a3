"""Types of the compiled kernel src/photogeom/parallelogram/_direct.c (see its header comment)."""

from typing import Any

OUT_STATISTIC: int
OUT_P_VALUE: int
OUT_IMPOSED: int
OUT_DISTANCES: int
OUT_MODEL: int
OUT_RATIO: int
OUT_ANGLE_DEG: int
OUT_ROTATION: int
OUT_CENTRE: int
OUT_SCALE: int
N_OUT: int
CODE_OK: int
CODE_NOT_FINITE: int
CODE_QUADRILATERAL: int
CODE_FLAT_ANGLE: int
CODE_IMPOSE: int
CODE_STEP1: int
CODE_STEP2: int
OBJECT_PARTLY: int
OBJECT_KNOWN: int
OBJECT_INF: int
REF_PARAMETERS: int
REF_CORNERS: int
REF_ROTATION: int
COV_MODEL: int
COV_DISTANCES: int
COV_RATIO: int
COV_ANGLE: int
COV_CENTRE: int
COV_OPK: int
REF_SECOND_FOUND: int
SECOND_MODEL: int
SECOND_ROTATION: int
SECOND_CENTRE: int
SECOND_RMS: int
N_SECOND: int
REF_ITERATIONS: int
N_REF: int
REFINE_OK: int
REFINE_SKIPPED: int
REFINE_GENERAL: int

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
    known: Any | None = None,
    /,
) -> None: ...
def refine(
    xy: Any,
    c: Any,
    sigma: Any,
    obj: Any,
    obj_stride: int,
    todo: Any,
    table: Any,
    extra: Any,
    second: Any,
    codes: Any,
    max_iterations: int,
    second_iterations: int,
    step_tolerance: float,
    rcond: float,
    max_step: float,
    near_affine_rms: float,
    /,
) -> None: ...
def covariances(extra: Any, outs: Any, /) -> None: ...
def finite_rows(table: Any, first: int, stop: int, out: Any, /) -> None: ...
