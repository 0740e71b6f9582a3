"""The read-out of sheet "parallelogram": every result beside its true value, each with the
equation of van den Heuvel (1997) it comes from."""

from __future__ import annotations

import math

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.rotation import opk_from_matrix
from photogeom.lab.sheets._parallelogram_model import (
    ALPHA,
    MC_SAMPLES,
    Solution,
    known_shape_text,
)

__all__ = ["Row", "readout_rows"]


def _f(v: float, digits: int = 4) -> str:
    """Fixed digits, "—" for NaN, no sign on a value that rounds to zero."""
    if not math.isfinite(v):
        return "—"
    text = f"{v:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def _vec(v: FloatArray, digits: int = 3) -> str:
    return ", ".join(_f(float(x), digits) for x in v)


Row = tuple[str, str, str]


def readout_rows(sol: Solution) -> tuple[Row, ...]:
    """The read-out rows (quantity, recovered, true) as formatted strings.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import readout_rows, solve
    >>> rows = readout_rows(solve(get_sheet("parallelogram").resolve()))
    >>> rows[2]  # (quantity, recovered, true)
    ('width/height ratio (eq. 17)', '1.3429', '1.3333')
    """
    return (
        *_shape_rows(sol),
        *_focal_rows(sol),
        *_orientation_rows(sol),
        *_spread_rows(sol),
    )


def _shape_rows(sol: Solution) -> list[Row]:
    """Distance ratios (both approaches), width/height ratio and angle."""
    sc = sol.scene
    cam = sc.camera
    true_d = np.linalg.norm(sc.corners - cam.projection_centre, axis=-1)
    true_d = true_d / true_d[0]
    res = sol.result
    rows: list[tuple[str, str, str]] = [
        (
            "distances d2, d3, d4 / d1, volumetric (eq. 4)",
            _vec(sol.distances_volumetric[1:], 5),
            _vec(true_d[1:], 5),
        ),
        (
            "distances d2, d3, d4 / d1, vanishing points (eq. 8)",
            _vec(sol.distances_vanishing[1:], 5),
            _vec(true_d[1:], 5),
        ),
        (
            "width/height ratio (eq. 17)",
            _f(float(res.width_height_ratio)),
            _f(sc.width / sc.height),
        ),
        ("angle at P1 (eq. 18)", _f(float(res.angle_deg), 3) + "°", _f(sc.angle_deg, 3) + "°"),
    ]
    return rows


def _focal_rows(sol: Solution) -> list[Row]:
    """The focal length, the denominator of eq. (19) and the rectangularity test."""
    sc, res = sol.scene, sol.result
    rows: list[Row] = []
    eq = {
        "rectangle": "rectangularity (eq. 19)",
        "ratio": "known ratio (eq. 17)",
        "angle": "known angle (eq. 18)",
        "diagonal": "known diagonal ratio (eq. 17)",
        "given": "given",
    }[sol.source]
    if sol.focal_message:
        rows.append(
            (
                f"focal length from {eq}",
                "not determinable: " + sol.focal_message,
                _f(sc.focal_length, 2) + " px",
            )
        )
    elif sol.source != "given" and sol.stated_message:
        rows.append(
            (
                f"focal length, {eq}",
                _f(float(res.focal_length), 2) + " px, but not "
                "determinable without noise: " + sol.stated_message,
                _f(sc.focal_length, 2) + " px",
            )
        )
    else:
        rows.append(
            (
                f"focal length, {eq}",
                _f(float(res.focal_length), 2) + " px",
                _f(sc.focal_length, 2) + " px",
            )
        )
    rows.append(("known shape parameter used", known_shape_text(sc, sol.source), "—"))
    if sol.source == "rectangle":
        # eq. (19) at P1 divides by (C2 - 1)(C4 - 1): zero when the axis is perpendicular
        den = (sol.ratios[1] - 1.0) * (sol.ratios[3] - 1.0)
        den_true = (sol.true_ratios[1] - 1.0) * (sol.true_ratios[3] - 1.0)
        rows.append(
            ("(C2 - 1)(C4 - 1), the denominator of eq. (19)", f"{den:.3e}", f"{den_true + 0.0:.3e}")
        )
    t = sol.rect_test
    verdict = "accepted" if bool(t.accepted) else "rejected"
    rows.append(
        (
            f"rectangularity test (eq. 20, c true, alpha {ALPHA:g})",
            f"z = {_f(float(t.statistic), 3)}, p = {_f(float(t.p_value), 3)}: {verdict}",
            "rectangle" if sc.rectangle else f"not a rectangle ({sc.angle_deg:g}°)",
        ),
    )
    return rows


def _orientation_rows(sol: Solution) -> list[Row]:
    """The projection centre and the angles, when the orientation was found."""
    cam = sol.scene.camera
    rows: list[Row] = []
    eo = sol.result.exterior_orientation
    if eo is not None:
        rows.append(
            (
                "projection centre X0 [m]",
                _vec(np.asarray(eo["projection_centre"])),
                _vec(cam.projection_centre),
            )
        )
        rows.append(
            (
                "omega, phi, kappa [deg]",
                _vec(np.asarray(eo["omega_phi_kappa_deg"])),
                _vec(np.degrees(opk_from_matrix(cam.rotation_matrix))),
            )
        )
    return rows


def _spread_rows(sol: Solution) -> list[Row]:
    """The Monte Carlo spread of X0 and c beside the stated standard deviations."""
    rows: list[Row] = []
    if sol.sigma > 0 and len(sol.mc_centres) > 1:
        # like for like: the Monte Carlo of an estimator beside that estimator's stated sd
        how = (
            ("the refinement", "refinement covariance")
            if sol.refined_mc
            else ("the direct solution", "its own, propagated through eqs. 4-26")
        )
        sd_mc = np.std(sol.mc_centres, axis=0, ddof=1)
        stated = (
            "—"
            if sol.stated_centre_cov is None
            else _vec(100 * np.sqrt(np.diag(sol.stated_centre_cov)), 2)
        )
        rows.append(
            (
                f"sd of X0 [cm]: Monte Carlo of {how[0]} | stated ({how[1]})",
                _vec(100 * sd_mc, 2),
                stated,
            )
        )
        if sol.source != "given" and len(sol.mc_focal) > 1:
            stated_c = (
                "not determinable"
                if sol.stated_focal_sd is None
                else _f(sol.stated_focal_sd, 2) + " px"
            )
            rows.append(
                (
                    f"sd of c: Monte Carlo of {how[0]} | stated ({how[1]})",
                    _f(float(np.std(sol.mc_focal, ddof=1)), 2) + " px",
                    stated_c,
                )
            )
        if not sol.refined_mc and sol.refined_centre_cov is not None:
            best = _vec(100 * np.sqrt(np.diag(sol.refined_centre_cov)), 2)
            if sol.source != "given" and sol.refined_focal_sd is not None:
                best += f"; c {_f(sol.refined_focal_sd, 2)} px"
            rows.append(
                (
                    "sd stated by the least-squares refinement (the optimum; mc_refine samples it)",
                    best,
                    "—",
                )
            )
    if sol.mc_failed:
        rows.append(
            ("Monte Carlo samples refused", f"{sol.mc_failed} of {MC_SAMPLES}", sol.mc_failure)
        )
    return rows
