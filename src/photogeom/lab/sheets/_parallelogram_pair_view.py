"""The pictures of the second camera on sheet "parallelogram" (van den Heuvel (1997),
section 7): its photo, its rays in the overview, the Monte Carlo of the base direction and
the read-out of the relative orientation beside the truth."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from photogeom._typing import FloatArray
from photogeom.core.rotation import opk_from_matrix
from photogeom.lab.drawing import Item, Panel, Points, Polyline, Style, Table
from photogeom.lab.sheets._parallelogram_model import MC_SAMPLES, Scene
from photogeom.lab.sheets._parallelogram_pair import PairSolution
from photogeom.lab.sheets._parallelogram_photo import photo_panel
from photogeom.lab.sheets._parallelogram_ranges import nice_ceil

__all__ = ["pair_cloud_panel", "pair_overview_layers", "pair_photo_panel", "pair_table"]

_RAYS_2 = Style(color="#9467bd", width=0.8)
_CENTRE_2 = Style(color="#9467bd", marker="diamond", width=0.0, size=9)
_CLOUD = Style(color="#9467bd", marker="circle", width=0.0, size=3, opacity=0.7)
_ELLIPSE = Style(color="#d62728", width=1.5)
_TRUE = Style(color="#222222", marker="diamond", width=0.0, size=9)


def pair_overview_layers(pair: PairSolution, scene: Scene) -> list[tuple[Any, Style, str]]:
    """The second camera in the overview: its rays to the corners and its centre."""
    X0 = pair.camera.projection_centre
    gap = np.full(3, np.nan)
    rays = np.concatenate([np.vstack([X0, p, gap]) for p in scene.corners])
    return [
        (rays, _RAYS_2, "rays of the second camera"),
        (X0[None, :], _CENTRE_2, "second projection centre"),
    ]


def pair_photo_panel(pair: PairSolution) -> Panel:
    """The second photo: corners, vanishing points (its own focal length)."""
    c2 = float(pair.camera.principal_distance)
    return photo_panel(pair.observed, c2, key="image_2", title=f"Photo 2 (c = {c2:,.0f} px, given)")


def _basis(pair: PairSolution) -> FloatArray:
    """Two unit vectors (3, 2) perpendicular to the true base direction: the principal
    axes of the stated covariance when there is one, else a fixed pair."""
    b = pair.true_base_direction
    cov = None if pair.stated is None else pair.stated.get("base_direction")
    if cov is not None and np.all(np.isfinite(cov)) and float(np.trace(cov)) > 0:
        vecs = np.linalg.eigh(np.asarray(cov))[1]
        return vecs[:, ::-1][:, :2]
    helper = np.array([0.0, 0.0, 1.0]) if abs(b[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    e1 = np.cross(b, helper)
    e1 = e1 / np.linalg.norm(e1)
    return np.stack([e1, np.cross(b, e1)], axis=-1)


def _base_axes_deg(pair: PairSolution) -> tuple[FloatArray, FloatArray | None]:
    """The Monte Carlo's base directions as angles (n, 2) from the truth along the two
    axes of :func:`_basis`, degrees, and the stated covariance (2, 2) in deg^2."""
    basis = _basis(pair)
    dev = np.degrees((pair.mc_base_direction - pair.true_base_direction) @ basis)
    cov = None if pair.stated is None else pair.stated.get("base_direction")
    cov2 = None if cov is None else np.degrees(1.0) ** 2 * (basis.T @ np.asarray(cov) @ basis)
    return dev, cov2


def pair_cloud_panel(pair: PairSolution) -> Panel:
    """The base directions of the Monte Carlo (degrees from the truth in the plane
    perpendicular to it) with the stated 1- and 2-sigma ellipses, +-3 sd of the larger
    axis in the steps of :func:`~photogeom.lab.sheets._parallelogram_ranges.nice_ceil`.
    The same layers in every frame (a refused pair at NaN, no stated ellipse as a gap),
    so a held key moves coordinates and, now and then, the axes' step."""
    dev, cov2 = _base_axes_deg(pair)
    rings = [np.full((1, 2), np.nan), np.full((1, 2), np.nan)]
    half = 0.01
    if cov2 is not None and np.all(np.isfinite(cov2)) and float(np.trace(cov2)) > 0:
        vals, vecs = np.linalg.eigh(cov2)
        half = 3.0 * math.sqrt(max(float(vals[-1]), 1e-30))
        t = np.linspace(0, 2 * np.pi, 97)
        circle = np.column_stack([np.cos(t), np.sin(t)])
        rings = [(circle * (k * np.sqrt(np.maximum(vals, 0.0)))) @ vecs.T for k in (1.0, 2.0)]
    elif len(dev):
        half = max(3.0 * float(np.max(np.std(dev, axis=0))), 1e-6)
    items: list[Item] = [
        Polyline(ring, _ELLIPSE, f"stated {k}-sigma ellipse")
        for k, ring in zip("12", rings, strict=True)
    ]
    cloud = np.full((MC_SAMPLES, 2), np.nan)
    cloud[: len(dev)] = dev
    items.append(Points(cloud, _CLOUD, "Monte Carlo base directions"))
    items.append(Points(np.zeros((1, 2)), _TRUE, "true base direction"))
    h = nice_ceil(half)
    return Panel(
        key="base_cloud",
        title="Base direction of 200 noisy pairs (section 7)",
        kind="plot",
        items=tuple(items),
        x_label="axis 1 [deg]",
        y_label="axis 2 [deg]",
        x_range=(-h, h),
        y_range=(-h, h),
        equal_aspect=True,
    )


def _f(v: float, digits: int = 4) -> str:
    """Fixed digits, "—" for NaN, no sign on a value that rounds to zero."""
    if not math.isfinite(v):
        return "—"
    text = f"{v:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def _vec(v: FloatArray, digits: int = 4) -> str:
    return ", ".join(_f(round(float(x), digits) + 0.0, digits) for x in v)  # never "-0.0000"


def _spread_rows(pair: PairSolution) -> list[tuple[str, str, str]]:
    """Monte Carlo standard deviations beside the stated (first-order) ones."""
    if len(pair.mc_scale_ratio) < 2:
        return []
    st = pair.stated
    dev, cov2 = _base_axes_deg(pair)
    opk = np.degrees(opk_from_matrix(pair.mc_rotation))
    opk = opk - np.degrees(opk_from_matrix(pair.true_rotation))
    opk = (opk + 180.0) % 360.0 - 180.0  # a kappa near +-180 stays continuous
    stated_base = "—" if cov2 is None else _vec(np.sqrt(np.maximum(np.diag(cov2), 0.0)), 4)
    stated_opk = "—" if st is None else _vec(np.sqrt(np.diag(st["omega_phi_kappa_deg"])), 4)
    stated_lam = "—" if st is None else _f(math.sqrt(float(st["scale_ratio"])), 5)
    return [
        (
            "sd base direction, axes 1, 2 [deg]: Monte Carlo | stated",
            _vec(np.std(dev, axis=0, ddof=1), 4),
            stated_base,
        ),
        (
            "sd omega, phi, kappa [deg]: Monte Carlo | stated",
            _vec(np.std(opk, axis=0, ddof=1), 4),
            stated_opk,
        ),
        (
            "sd lambda: Monte Carlo | stated",
            _f(float(np.std(pair.mc_scale_ratio, ddof=1)), 5),
            stated_lam,
        ),
    ]


def pair_table(pair: PairSolution) -> Table:
    """The relative orientation recovered from the two noisy photos beside the truth, and
    the Monte Carlo spread beside the stated one.

    Examples
    --------
    >>> from photogeom.lab.sheets import get_sheet
    >>> from photogeom.lab.sheets.parallelogram import solve
    >>> from photogeom.lab.sheets._parallelogram_pair import solve_pair
    >>> from photogeom.lab.sheets._parallelogram_pair_view import pair_table
    >>> params = get_sheet("parallelogram").resolve({"sigma": 0.0})
    >>> row = pair_table(solve_pair(params, solve(params))).rows[2]
    >>> row[0], row[1] == row[2]
    ('scale ratio lambda (eq. 28)', True)
    """
    true_opk = np.degrees(opk_from_matrix(pair.true_rotation))
    rows: list[tuple[str, str, str]] = []
    ro = None if pair.result is None else pair.result.relative_orientation
    if ro is None:
        rows.append(("relative orientation", "not found: " + pair.message, "—"))
    else:
        rows += [
            (
                "base direction, frame 1 (eq. 27)",
                _vec(np.asarray(ro.base_direction)),
                _vec(pair.true_base_direction),
            ),
            (
                "R 2 -> 1: omega, phi, kappa [deg]",
                _vec(np.asarray(ro["omega_phi_kappa_deg"]), 3),
                _vec(true_opk, 3),
            ),
            (
                "scale ratio lambda (eq. 28)",
                _f(float(np.asarray(ro.scale_ratio)), 5),
                _f(pair.true_scale_ratio, 5),
            ),
        ]
    rows += _spread_rows(pair)
    if pair.stated is None and pair.stated_message:
        rows.append(("stated covariance", "not available: " + pair.stated_message, "—"))
    if pair.mc_failed:
        rows.append(
            ("Monte Carlo pairs refused", f"{pair.mc_failed} of {MC_SAMPLES}", pair.mc_failure)
        )
    return Table(
        ("quantity", "recovered", "true"),
        tuple(rows),
        title="Relative orientation, section 7 (stated: first order, same estimator)",
    )
