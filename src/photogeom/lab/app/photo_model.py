"""The photo mode's model: photos (the default and uploads), the upload checks, and the
analysis of four corners (orientation, rectangularity test, rectified plane).

No Dash here; :mod:`photogeom.lab.app.photo` builds the page and its callbacks on it. The
default photo is the left image of the Middlebury "Motorcycle" pair that ships with
scikit-image, with its calibration (focal length 994.978 px, principal point (311.193,
254.877) px); the second sample is a chessboard rendered by a known camera
(:func:`sample_photo`). The pose is given in a frame on the rectangle: origin P1, X along P1P2,
Y along P1P4, Z = X x Y, in units of the height |P1P4| (a single photo has no scale).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from photogeom.errors import DegenerateConfigurationError, InputError, PhotogeomError
from photogeom.imaging import Rectification, rectify_parallelogram
from photogeom.lab.app._photo_sources import (
    DEFAULT_CORNERS,
    MAX_UPLOAD_BYTES,
    MAX_UPLOAD_PIXELS,
    MOTORCYCLE_FOCAL,
    MOTORCYCLE_PP,
    PHOTO_URL,
    PHOTOS,
    SAMPLE_FOCAL,
    Photo,
    decode_upload,
    default_photo,
    sample_corners,
    sample_photo,
    upload_corners,
)
from photogeom.lab.sheets.base import as_number, quote
from photogeom.parallelogram import OrientationResult, orient_parallelogram

#: The choices of "focal length used": estimated from the rectangle, or calibrated.
MODES = ("estimate", "calibrated")
#: The principal point may lie at most this far from the photo's origin, pixels.
PP_LIMIT = 1e6

__all__ = [
    "DEFAULT_CORNERS",
    "MAX_UPLOAD_BYTES",
    "MAX_UPLOAD_PIXELS",
    "MODES",
    "MOTORCYCLE_FOCAL",
    "MOTORCYCLE_PP",
    "PHOTOS",
    "PHOTO_URL",
    "PP_LIMIT",
    "SAMPLE_FOCAL",
    "Analysis",
    "Photo",
    "analyse",
    "decode_upload",
    "default_photo",
    "format_corners",
    "format_principal_point",
    "parse_corners",
    "parse_principal_point",
    "sample_corners",
    "sample_photo",
    "upload_corners",
]


# --------------------------------------------------------------------------------------
# the analysis (pure: no Dash)
# --------------------------------------------------------------------------------------
@dataclass(eq=False)
class Analysis:
    """What the page shows for a photo and four corners.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import analyse, sample_corners, sample_photo
    >>> an = analyse(sample_photo(), sample_corners())
    >>> round(float(an.estimated.focal_length), 1), an.message
    (800.0, '')
    """

    corners: NDArray[np.float64]
    estimated: OrientationResult | None = None
    estimate_message: str = ""
    calibrated: OrientationResult | None = None
    calibrated_message: str = ""
    used: OrientationResult | None = None
    rectified: Rectification | None = None
    rectify_message: str = ""
    rows: list[tuple[str, str, str]] = field(default_factory=list)
    message: str = ""
    #: "error" (something could not be computed) or "info" (a teaching point: the plane
    #: is nearly parallel to the image, so the focal length is not estimable and the
    #: calibrated one is used; nothing is wrong)
    message_kind: str = "error"
    estimate_degenerate: bool = False

    def to_json(self) -> dict[str, Any]:
        """The output JSON of the solution shown (``OrientationResult.to_json``, as
        ``photogeom orient`` writes it) plus the input corners."""
        if self.used is None:
            raise InputError(self.message or "there is no solution to export")
        out = self.used.to_json()
        out["image_points"] = self.corners.tolist()
        return out


def _orient(
    pp: tuple[float, float],
    corners: NDArray[np.float64],
    sigma: float,
    focal: float | None,
    ratio: float | None,
) -> OrientationResult:
    """One call of the library; with ``ratio`` also the pose in the rectangle's frame."""
    obj = None
    if ratio is not None:
        obj = [[0.0, 0.0, 0.0], [ratio, 0.0, 0.0], [ratio, 1.0, 0.0], [0.0, 1.0, 0.0]]
    return orient_parallelogram(
        corners,
        frame="pixel",
        principal_point=pp,
        focal_length=focal,
        shape="rectangle",
        object_points=obj,
        sigma=sigma,
    )


def analyse(
    photo: Photo,
    corners: Any,
    *,
    mode: str = "estimate",
    sigma: float = 1.0,
    focal_length: float | None = None,
    principal_point: tuple[float, float] | None = None,
) -> Analysis:
    """Orient the photo from the four corners of a rectangle and rectify the plane.

    Parameters
    ----------
    photo : Photo
    corners : array-like, shape (4, 2)
        P1..P4 in pixels (u right, v down), cyclic order.
    mode : {"estimate", "calibrated"}
        Which focal length the pose, the rectified image and the export use.
    sigma : float
        Standard deviation of the corner coordinates, pixels.
    focal_length : float, optional
        The calibrated focal length in pixels (overrides the photo's own).
    principal_point : (float, float), optional
        (u0, v0) in pixels (overrides the photo's own: its calibration, or the centre).

    Returns
    -------
    Analysis
        Never raises for bad geometry: the messages say what could not be computed.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import DEFAULT_CORNERS, analyse, default_photo
    >>> an = analyse(default_photo(), DEFAULT_CORNERS)  # the shelf, seen nearly face-on
    >>> an.message_kind, an.used is not None
    ('info', True)
    >>> an.rows[0][0]
    'focal length from the rectangle (eq. 19)'
    """
    if not isinstance(mode, str) or mode not in MODES:
        raise InputError(f"mode: unknown value {quote(mode)}; valid choices are {', '.join(MODES)}")
    uv = np.asarray(corners, dtype=np.float64)
    if uv.shape != (4, 2) or not np.all(np.isfinite(uv)):
        raise InputError(f"corners: expected four finite (u, v) pairs, got shape {uv.shape}")
    if not (math.isfinite(sigma) and sigma > 0):
        raise InputError(f"sigma: expected a positive number of pixels, got {quote(sigma)}")
    f_cal = focal_length if focal_length is not None else photo.focal_length
    pp = photo.principal_point if principal_point is None else principal_point
    if len(pp) != 2 or not all(math.isfinite(float(x)) and abs(float(x)) <= PP_LIMIT for x in pp):
        raise InputError(
            f"principal point: expected two numbers (u0, v0) within ±{PP_LIMIT:g} px, "
            f"got {quote(pp)}"
        )
    pp = (float(pp[0]), float(pp[1]))
    an = Analysis(uv)
    _orient_both(an, pp, sigma, f_cal)
    if mode == "calibrated":
        an.used = an.calibrated if an.calibrated is not None else an.estimated
    else:
        an.used = an.estimated if an.estimated is not None else an.calibrated
    an.message_kind, an.message = _message(an, mode, f_cal)
    if an.used is not None:
        try:
            an.rectified = rectify_parallelogram(
                photo.image, uv, float(an.used.width_height_ratio), 90.0, max_side=768
            )
        except PhotogeomError as exc:
            an.rectify_message = str(exc)
    an.rows = _rows(an, f_cal)
    return an


def _orient_both(an: Analysis, pp: tuple[float, float], sigma: float, f_cal: float | None) -> None:
    """Orient with the focal length estimated and, when one is known, with ``f_cal``;
    each a first call for the width/height ratio, a second for the pose on the
    rectangle."""
    uv = an.corners
    try:
        first = _orient(pp, uv, sigma, None, None)
        an.estimated = _orient(pp, uv, sigma, None, float(first.width_height_ratio))
    except DegenerateConfigurationError as exc:
        an.estimate_message = str(exc)
        an.estimate_degenerate = True
    except PhotogeomError as exc:
        an.estimate_message = str(exc)
    if f_cal is not None:
        try:
            first = _orient(pp, uv, sigma, f_cal, None)
            an.calibrated = _orient(pp, uv, sigma, f_cal, float(first.width_height_ratio))
        except PhotogeomError as exc:
            an.calibrated_message = str(exc)


def _message(an: Analysis, mode: str, f_cal: float | None) -> tuple[str, str]:
    """(kind, text) of the message bar: "error" for what could not be computed, "info"
    for the teaching point of a plane nearly parallel to the image; "" when all is well."""
    if an.used is None:
        message = (
            "No orientation: "
            + (an.estimate_message or "the focal length could not be estimated")
            + (
                ""
                if f_cal is not None
                else ". Type the camera's focal length, or place the corners on a rectangle "
                "seen at an angle"
            )
        )
        if an.calibrated_message:
            message += f"; with the focal length given: {an.calibrated_message}"
        return "error", message
    if mode == "estimate" and an.estimated is None and an.estimate_degenerate:
        # eq. (19) is 0/0 when the plane is (nearly) parallel to the image: a lesson
        return "info", (
            "Teaching point: the focal length cannot be estimated here because the "
            "rectangle's plane is nearly parallel to the image (eq. 19 becomes 0/0), so the "
            "calibrated focal length is used; drag the corners onto a rectangle seen at an "
            "angle to see it estimated."
        )
    if mode == "estimate" and an.estimated is None:
        return "error", (
            "The focal length cannot be estimated from this rectangle ("
            + an.estimate_message
            + "); the calibrated one is used."
        )
    if mode == "calibrated" and an.calibrated is None:
        return "error", (
            "No calibrated focal length is known for this photo: the estimated one is used."
            if f_cal is None
            else f"With the focal length given: {an.calibrated_message}"
        )
    return "error", ""


def _num(v: Any, digits: int = 2) -> str:
    x = float(np.asarray(v))
    return f"{x:,.{digits}f}" if math.isfinite(x) else "—"


def _rows(an: Analysis, f_cal: float | None) -> list[tuple[str, str, str]]:
    rows: list[tuple[str, str, str]] = []
    cal = "—" if f_cal is None else f"{f_cal:,.3f} px (calibrated)"
    if an.estimated is not None:
        sd = an.estimated.covariance.get("focal_length")
        text = _num(an.estimated.focal_length) + " px"
        if sd is not None:
            text += f" ± {_num(np.sqrt(sd))}"
        rows.append(("focal length from the rectangle (eq. 19)", text, cal))
    else:
        rows.append(
            (
                "focal length from the rectangle (eq. 19)",
                "not determinable: " + an.estimate_message,
                cal,
            )
        )
    if an.calibrated is not None and an.calibrated.rectangularity is not None:
        r = an.calibrated.rectangularity
        verdict = "accepted" if bool(np.asarray(r["accepted"])) else "rejected"
        rows.append(
            (
                f"rectangularity test (eq. 20, calibrated c, alpha {r['alpha']:g})",
                f"z = {_num(r['statistic'], 3)}, p = {_num(r['p_value'], 3)}: {verdict}",
                "needs a known focal length",
            )
        )
    elif f_cal is None:
        rows.append(("rectangularity test (eq. 20)", "—", "needs a known focal length"))
    for label, res in (("estimated c", an.estimated), ("calibrated c", an.calibrated)):
        if res is None:
            continue
        rows.append(
            (f"width/height |P1P2|/|P1P4| ({label}, eq. 17)", _num(res.width_height_ratio, 4), "")
        )
        eo = res.exterior_orientation
        if eo is not None:
            rows.append(
                (
                    f"projection centre ({label}) [|P1P4|]",
                    ", ".join(_num(v, 3) for v in np.asarray(eo["projection_centre"])),
                    "frame on the rectangle: P1, X along P1P2, Y along P1P4",
                )
            )
            rows.append(
                (
                    f"omega, phi, kappa ({label}) [deg]",
                    ", ".join(_num(v, 3) for v in np.asarray(eo["omega_phi_kappa_deg"])),
                    "",
                )
            )
    if an.used is not None:
        d = ", ".join(_num(v, 4) for v in np.asarray(an.used.distances)[1:])
        rows.append(("distances d2, d3, d4 / d1 (eq. 4)", d, ""))
    return rows


# --------------------------------------------------------------------------------------
# the page
# --------------------------------------------------------------------------------------
def format_corners(corners: Any) -> str:
    """(4, 2) pixels -> ``"u1 v1; u2 v2; u3 v3; u4 v4"`` with 0.1 px.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import DEFAULT_CORNERS, format_corners
    >>> format_corners(DEFAULT_CORNERS)
    '344.0 93.0; 701.0 104.0; 701.0 166.0; 344.0 158.0'
    """
    return "; ".join(f"{u:.1f} {v:.1f}" for u, v in np.asarray(corners, dtype=float))


def format_principal_point(pp: tuple[float, float]) -> str:
    """(u0, v0) -> ``"u0 v0"``.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import format_principal_point
    >>> format_principal_point((311.193, 254.877))
    '311.193 254.877'
    """
    return f"{pp[0]:g} {pp[1]:g}"


def parse_principal_point(text: Any) -> tuple[float, float]:
    """``"u0 v0"`` (pixels; a comma is allowed) -> (u0, v0); InputError otherwise.

    Each number is a plain ASCII decimal within ±:data:`PP_LIMIT`.

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import parse_principal_point
    >>> parse_principal_point("311.2 254.9")
    (311.2, 254.9)
    """
    why = f"principal point: expected two numbers 'u0 v0' in pixels, got {quote(text)}"
    if not isinstance(text, str):
        raise InputError(why)
    parts = text.replace(",", " ").split()
    if len(parts) != 2:
        raise InputError(why)
    try:
        u0, v0 = (as_number(x, "principal point") for x in parts)
    except InputError:
        raise InputError(why) from None
    if not all(math.isfinite(x) and abs(x) <= PP_LIMIT for x in (u0, v0)):
        raise InputError(
            f"principal point: expected numbers within ±{PP_LIMIT:g} px, got {quote(text)}"
        )
    return u0, v0


def parse_corners(text: Any) -> NDArray[np.float64]:
    """``"u1 v1; u2 v2; u3 v3; u4 v4"`` (commas allowed) -> (4, 2); InputError otherwise.

    Each number is a plain ASCII decimal (see :func:`photogeom.lab.sheets.base.as_number`).

    Examples
    --------
    >>> from photogeom.lab.app.photo_model import parse_corners
    >>> parse_corners("1 2; 3 4; 5 6; 7 8").tolist()
    [[1.0, 2.0], [3.0, 4.0], [5.0, 6.0], [7.0, 8.0]]
    """
    example = (
        "corners: expected four pairs 'u v' separated by ';', e.g. '10 20; 90 20; 90 70; 10 70'"
    )
    if not isinstance(text, str) or len(text) > 1000:
        raise InputError(example)
    parts = [p for p in text.replace(",", " ").split(";") if p.strip()]
    try:
        values = [[as_number(x, "corners") for x in p.split()] for p in parts]
    except InputError:
        raise InputError(example) from None
    if len(values) != 4 or any(len(v) != 2 for v in values):
        raise InputError(
            f"corners: expected four pairs 'u v' separated by ';', got {len(values)} entries"
        )
    uv = np.array(values, dtype=np.float64)
    if not np.all(np.isfinite(uv)):
        raise InputError("corners: expected finite numbers")
    return uv
