"""The photo tool's read-out of a solved camera and every measured item's residual.

The rows are (quantity, estimate ± sigma, note): the focal length with its 35 mm
equivalent, the principal point when estimated, omega/phi/kappa, the projection centre
when a scale is known, the global test with its p-value and the largest residual. The
35 mm equivalent follows Blender's camera (as :mod:`photogeom.export.blender` writes it,
and fSpy): a sensor of 36 mm across the photo's longer side, f_35 = c * 36 / max(w, h).

Residuals (pixels) are from ``orient_camera``'s ``line_residuals``: a segment's is the
larger distance of its two endpoints from its adjusted line, a corner's the distance of
the measured from the adjusted corner; listed in the order of the input (with lines alone
the first two segments of each direction are the sides: they are listed with their
direction).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from photogeom.export import SENSOR_MM
from photogeom.parallelogram import CameraResult

__all__ = ["equivalent_35mm", "line_residuals", "readout_rows"]

_SIDE_OF = {("direction_1", 0): 0, ("direction_2", 1): 1, ("direction_1", 1): 2}
_SIDE_OF[("direction_2", 0)] = 3


def equivalent_35mm(focal_px: float, size: tuple[int, int]) -> float:
    """The focal length in mm of a 36 mm sensor across the longer side.

    Examples
    --------
    >>> round(equivalent_35mm(1000.0, (900, 600)), 3)
    40.0
    """
    return focal_px * SENSOR_MM / max(size)


def _segment_values(r: Any) -> list[float]:
    a = np.abs(np.asarray(r, float)).reshape(-1, 2)
    return [float(v) for v in a.max(axis=1)]


def _item_residuals(item: Any, res: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"corners": None, "sides": None}
    if "image_points" in res:
        out["corners"] = [float(v) for v in np.hypot(*np.asarray(res["image_points"], float).T)]
    lines_only = item.get("image_points") is None and item.get("sides") is None
    sides = _segment_values(res["sides"]) if "sides" in res else []
    for j, key in enumerate(("direction_1", "direction_2")):
        extra = _segment_values(res[key]) if key in res else []
        if lines_only:
            out[key] = [sides[_SIDE_OF[key, 0]], sides[_SIDE_OF[key, 1]], *extra]
        else:
            out[key] = extra
        del j
    if not lines_only and item.get("sides") is not None:
        out["sides"] = sides
    return out


def line_residuals(m: Any, result: CameraResult) -> dict[str, Any]:
    """The answer's ``residuals``: ``{"parallelograms": [per input item, None when left
    out], "axis_lines": {...} (when measured), "sigma"}``."""
    items = m.source.get("parallelograms") or []
    per: list[dict[str, Any] | None] = [None] * len(items)
    for pos, k in enumerate(m.kept):
        per[k] = _item_residuals(items[k], result.parallelograms[pos].residuals)
    out: dict[str, Any] = {"parallelograms": per, "sigma": m.sigma}
    given = m.source.get("axis_lines")
    if isinstance(given, dict):
        solved = result.axis_line_residuals
        out["axis_lines"] = {
            axis: _segment_values(solved[axis]) if axis in solved else [None] * len(segs)
            for axis, segs in given.items()
            if isinstance(segs, list)
        }
    return out


def _pm(value: float, variance: Any, digits: int = 2) -> str:
    text = f"{value:,.{digits}f}"
    if variance is not None and math.isfinite(float(variance)) and float(variance) >= 0:
        text += f" ± {math.sqrt(float(variance)):,.{digits}f}"
    return text


def _diag(cov: Any) -> list[Any]:
    return [None] * 3 if cov is None else list(np.diag(np.asarray(cov, float)))


def _largest(residuals: dict[str, Any]) -> float:
    values: list[float] = []
    for item in residuals["parallelograms"]:
        for key in ("corners", "sides", "direction_1", "direction_2"):
            values += (item or {}).get(key) or []
    for segs in residuals.get("axis_lines", {}).values():
        values += segs
    values = [v for v in values if v is not None]
    return max(values) if values else math.nan


def _test_row(result: CameraResult) -> list[str]:
    test = result.global_test
    if test.dof == 0 or test.p_value is None:
        return ["Global test", "no redundancy: add a segment or a corner to test", ""]
    word = "accepted" if test.accepted else "rejected"
    return [
        "Global test",
        f"χ² = {test.chi2:.3g} on {test.dof}, p = {test.p_value:.3g}: {word}",
        f"α = {test.alpha:g}",
    ]


def readout_rows(
    result: CameraResult, size: tuple[int, int], residuals: dict[str, Any], truth: Any
) -> list[list[str]]:
    """The read-out's rows [quantity, estimate ± sigma, note] (truth in the note when
    the photo's camera is known).

    Examples
    --------
    >>> from photogeom.lab.app._photo_scene import default_measurement
    >>> from photogeom.lab.app._photo_solve import solve_measurement
    >>> rows = solve_measurement(default_measurement())["readout"]
    >>> rows[0][0], rows[0][2]
    ('Focal length', '35 mm equiv. 40.00 mm (36 mm across the longer side) · truth 1,000.00 px')
    """
    cam = result.camera
    cov = cam.covariance
    var_c = cov.get("focal_length")
    mm = equivalent_35mm(1.0, size)
    note = f"35 mm equiv. {cam.focal_length * mm:,.2f} mm (36 mm across the longer side)"
    truth = truth or {}
    if truth.get("focal_length") is not None:
        note += f" · truth {truth['focal_length']:,.2f} px"
    rows = [["Focal length", _pm(cam.focal_length, var_c) + " px", note]]
    pp_cov = cov.get("principal_point")
    if pp_cov is not None and float(np.trace(np.asarray(pp_cov, float))) > 0:
        sd = _diag(pp_cov)
        pp = np.asarray(cam.principal_point, float)
        t = truth.get("principal_point")
        rows.append(
            [
                "Principal point",
                ", ".join(_pm(v, s, 1) for v, s in zip(pp, sd, strict=True)) + " px",
                "estimated" + ("" if t is None else f" · truth {t[0]:.1f}, {t[1]:.1f}"),
            ]
        )
    opk = np.asarray(cam.omega_phi_kappa_deg, float)
    t_opk = truth.get("omega_phi_kappa_deg")
    rows.append(
        [
            "ω φ κ",
            ", ".join(
                _pm(v, s) for v, s in zip(opk, _diag(cov.get("omega_phi_kappa_deg")), strict=True)
            )
            + " °",
            "" if t_opk is None else "truth " + ", ".join(f"{v:.2f}" for v in t_opk),
        ]
    )
    if cam.projection_centre is not None:
        X0 = np.asarray(cam.projection_centre, float)
        sd = _diag(cov.get("projection_centre"))
        t_X0 = truth.get("projection_centre")
        rows.append(
            [
                "X0",
                ", ".join(_pm(v, s, 3) for v, s in zip(X0, sd, strict=True)),
                f"object frame: {result.datum}"
                + ("" if t_X0 is None else " · truth " + ", ".join(f"{v:.3f}" for v in t_X0)),
            ]
        )
    rows.append(_test_row(result))
    rows.append(
        [
            "Largest residual",
            f"{_largest(residuals):.3f} px",
            f"σ = {residuals['sigma']:g} px",
        ]
    )
    return rows
