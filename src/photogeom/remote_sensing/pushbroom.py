"""Push-broom (line) scanners: ground -> image by iteration, image -> ground, and the
restitution of a forward / backward pair by the strict intersection.

Grabmaier (ITC), "Push broom scanner(s)". A line sensor images one line at each instant t. Its
photo frame is that of a frame camera (x along the flight, y across, image vector
``(x - x_h, y - y_h, -c)``), with the sensor line on ``x = 0``: a pixel ``j`` has
``y = j0 - j`` (``j0 = (pixels - 1) / 2``; photo units are pixels, so c is the principal
distance in pixels). The interior orientation is c and the principal point
``(x_h, y_h)`` (pixels; usually 0, 0): ``x_h`` lies across the sensor line (along the
flight) and turns the scan plane about the sensor's y axis by ``-atan(x_h / c)``, ``y_h``
lies along the sensor line. Pixel 0 is at the left end of the line looking along the
flight: an image drawn with the lines upwards (in flight direction) and pixels to the
right shows the ground as seen from above. Line ``l`` is imaged at ``t = l * line_period``.

The sensor is tilted about its y axis by the look angle ``tilt`` (positive: forward,
negative: backward), and the platform carries it along the trajectory::

    X0(t) = a0 + a1 t + a2 t^2              (each of X, Y, Z; metres, m/s, m/s^2)
    (omega, phi, kappa)(t) = b0 + b1 t + b2 t^2              (rad, rad/s, rad/s^2)
    R(t) = R_opk(omega, phi, kappa) @ R_phi(-tilt)

**Ground -> image.** A point X is imaged at the time t where it lies in the scan plane,
``x(t) = x_h - c r1(t).(X - X0(t)) / r3(t).(X - X0(t)) = 0`` (Grabmaier's eq. (2) solved for
the image point, on the line ``x = 0``), i.e. ``f(t) = n(t).(X - X0(t)) = 0`` with the
scan-plane normal ``n = c r1 - x_h r3`` (``= R (c, 0, -x_h)``; ``n = c r1`` for ``x_h = 0``); then
``y = y_h - c r2.(X - X0) / r3.(X - X0)``. Grabmaier's first version (straight flight, fixed
attitude: parallel projection along the flight, central across it) solves this directly,
``t = n.(X - X0(0)) / n.V`` (:func:`ground_to_image_parallel`). In general Grabmaier
plans three fixed iterations; here Newton's method on f with the analytic derivative
``f'(t) = dn/dt.(X - X0) - n.dX0/dt`` runs until the step is below a tolerance in lines,
and reports the iterations used per point (:meth:`PushbroomScanner.ground_to_image`).

**Image -> ground.** The ray ``X0(t) + s R(t) (-x_h, y - y_h, -c)`` meets a plane ``Z = h``
directly, a DTM ``Z = h(X, Y)`` by fixed-point iteration on the height.

**Restitution.** The rays of a point's image in the forward and in the backward image,
taken with erroneous orientations (exterior: :meth:`PolynomialTrajectory.perturbed`;
interior: :meth:`LineSensor.perturbed`), are intersected by the common perpendicular
(Grabmaier's eq. (4), :func:`photogeom.core.intersection.intersect_strict`); its length is
the parallax.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from photogeom._typing import BoolArray, FloatArray
from photogeom.core.intersection import Intersection, intersect_strict
from photogeom.core.rotation import matrix_from_opk
from photogeom.core.validation import as_array, as_positive
from photogeom.errors import DegenerateConfigurationError, InputError
from photogeom.remote_sensing.trajectory import PolynomialTrajectory

__all__ = [
    "GroundToImage",
    "LineSensor",
    "PushbroomScanner",
    "ground_to_image_parallel",
    "restitute_pair",
]

HeightFunction = Callable[[FloatArray, FloatArray], FloatArray]


@dataclass(frozen=True)
class LineSensor:
    """A linear array sensor.

    Attributes
    ----------
    principal_distance : float
        c in pixels (focal length / pixel pitch).
    pixels : int
        Number of pixels of the line (>= 2).
    tilt : float
        Look angle along the flight in radians; positive looks forward.
    line_period : float
        Seconds between two lines.
    principal_point : tuple of float, shape (2,)
        ``(x_h, y_h)`` in pixels: x_h across the sensor line (along the flight), y_h along
        it. The image vector of pixel j is ``(-x_h, j0 - j - y_h, -c)``.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import LineSensor
    >>> sensor = LineSensor(principal_distance=1000.0, pixels=101, tilt=np.radians(20.0))
    >>> sensor.centre_pixel, sensor.scan_normal.round(6) + 0.0
    (50.0, array([1., 0., 0.]))
    """

    principal_distance: float
    pixels: int
    tilt: float = 0.0
    line_period: float = 1e-3
    principal_point: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        as_positive(self.principal_distance, "principal_distance")
        as_positive(self.line_period, "line_period")
        if int(self.pixels) != self.pixels or self.pixels < 2:
            raise InputError(f"pixels: expected an integer >= 2, got {self.pixels!r}")
        if not abs(float(as_array(self.tilt, "tilt"))) < np.pi / 2:
            raise InputError(f"tilt: expected |tilt| < 90 degrees, got {self.tilt!r} rad")
        pp = as_array(self.principal_point, "principal_point", (2,))
        if pp.shape != (2,):
            raise InputError(f"principal_point: expected (x_h, y_h), got shape {pp.shape}")
        object.__setattr__(self, "principal_point", (float(pp[0]), float(pp[1])))
        look = float(self.tilt) - math.atan2(pp[0], float(self.principal_distance))
        if not abs(look) < np.pi / 2:
            raise InputError(
                f"principal_point: x_h = {pp[0]:g} px turns the scan plane to "
                f"{math.degrees(look):.1f} deg from the nadir; it must stay within 90 deg"
            )

    def perturbed(
        self, principal_distance_error: float = 0.0, principal_point_error: ArrayLike = (0, 0)
    ) -> LineSensor:
        """The same sensor with interior orientation errors added (pixels).

        Parameters
        ----------
        principal_distance_error : float
            dc, pixels; ``c + dc`` must stay positive.
        principal_point_error : array-like, shape (2,)
            ``(dx_h, dy_h)``, pixels.

        Raises
        ------
        DegenerateConfigurationError
            If the principal distance with its error is not positive.
        """
        dc = float(as_array(principal_distance_error, "principal_distance_error"))
        dpp = as_array(principal_point_error, "principal_point_error", (2,))
        if dpp.shape != (2,):
            raise InputError(f"principal_point_error: expected (dx_h, dy_h), got {dpp.shape}")
        c = float(self.principal_distance) + dc
        if not c > 0:
            raise DegenerateConfigurationError(
                f"principal_distance_error: c + dc = {c:g} px; the principal distance must "
                "stay positive"
            )
        x_h, y_h = self.principal_point
        pp = (x_h + float(dpp[0]), y_h + float(dpp[1]))
        return LineSensor(c, self.pixels, self.tilt, self.line_period, pp)

    @property
    def centre_pixel(self) -> float:
        """j0 = (pixels - 1) / 2: the pixel on the principal point."""
        return (self.pixels - 1) / 2.0

    @property
    def mounting(self) -> FloatArray:
        """R_phi(-tilt), shape (3, 3): sensor frame -> platform frame."""
        return matrix_from_opk([0.0, -self.tilt, 0.0])

    @property
    def scan_normal(self) -> FloatArray:
        """Unit normal (3,) of the scan plane in the sensor frame: ``(c, 0, -x_h)``
        normalised, normal to every image vector ``(-x_h, y - y_h, -c)``."""
        n = np.array([float(self.principal_distance), 0.0, -self.principal_point[0]])
        return n / np.linalg.norm(n)


def _scan_normal_and_rate(
    opk: FloatArray, rate: FloatArray, m: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """r1 = R_opk m and its time derivative, each (N, 3), without building matrices.

    ``R = R_omega R_phi R_kappa``; ``m`` (3,) is the scan-plane normal in the platform
    frame (mounting @ scan_normal; the mounting's first column for x_h = 0), so r1 is the
    normal of the scan plane. ``rate`` (N, 3) holds d(omega, phi, kappa)/dt:
    dr1/dt = w' R_omega' R_phi R_kappa m + p' R_omega R_phi' R_kappa m
    + k' R_omega R_phi R_kappa' m.
    """
    so, co = np.sin(opk[:, 0]), np.cos(opk[:, 0])
    sp, cp = np.sin(opk[:, 1]), np.cos(opk[:, 1])
    sk, ck = np.sin(opk[:, 2]), np.cos(opk[:, 2])
    m0, m1, m2 = m
    # v = R_kappa m, vk = R_kappa' m
    v0, v1 = ck * m0 - sk * m1, sk * m0 + ck * m1
    vk0, vk1 = -sk * m0 - ck * m1, ck * m0 - sk * m1

    def phi(x0: FloatArray, x1: FloatArray, x2: FloatArray | float) -> tuple[FloatArray, ...]:
        return cp * x0 + sp * x2, x1, -sp * x0 + cp * x2

    def omega(x0: FloatArray, x1: FloatArray, x2: FloatArray) -> FloatArray:
        return np.stack([x0, co * x1 - so * x2, so * x1 + co * x2], axis=-1)

    w0, w1, w2 = phi(v0, v1, m2)  # R_phi v
    r1 = omega(w0, w1, w2)
    d_omega = np.stack([np.zeros_like(w0), -so * w1 - co * w2, co * w1 - so * w2], axis=-1)
    d_phi = omega(-sp * v0 + cp * m2, np.zeros_like(v0), -cp * v0 - sp * m2)
    d_kappa = omega(*phi(vk0, vk1, 0.0))
    dr1 = rate[:, 0:1] * d_omega + rate[:, 1:2] * d_phi + rate[:, 2:3] * d_kappa
    return r1, dr1


@dataclass(frozen=True)
class GroundToImage:
    """Image coordinates of ground points, with the iteration's per-point status.

    Attributes
    ----------
    line : ndarray, shape (...)
        Line number (t / line_period), fractional.
    pixel : ndarray, shape (...)
        Pixel coordinate j = j0 - y along the sensor line (fractional; 0 .. pixels - 1
        inside; 0 at the left end looking along the flight).
    time : ndarray, shape (...)
        Imaging time, seconds.
    iterations : ndarray of int, shape (...)
        Newton iterations used for each point (0 for the direct formula).
    converged : ndarray of bool, shape (...)
        False where the tolerance was not reached (line, pixel are the last iterate).
    in_front : ndarray of bool, shape (...)
        True where the point lies in front of the sensor (``r3.(X - X0) < 0``).

    Examples
    --------
    >>> from photogeom.remote_sensing import LineSensor, PolynomialTrajectory, PushbroomScanner
    >>> path = PolynomialTrajectory.straight([0.0, 0.0, 1000.0], [100.0, 0.0, 0.0])
    >>> scanner = PushbroomScanner(LineSensor(1000.0, 101, line_period=0.01), path)
    >>> img = scanner.ground_to_image([[50.0, 20.0, 0.0]])
    >>> img.line.round(6), img.pixel.round(6), img.inside
    (array([50.]), array([30.]), array([ True]))
    """

    line: FloatArray
    pixel: FloatArray
    time: FloatArray
    iterations: NDArray[np.int64]
    converged: BoolArray
    in_front: BoolArray

    @property
    def inside(self) -> BoolArray:
        """Imaged at all: converged and in front of the sensor (pixel range not checked)."""
        return self.converged & self.in_front


@dataclass(frozen=True)
class PushbroomScanner:
    """A line sensor on a trajectory (see the module text for the model).

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import LineSensor, PolynomialTrajectory, PushbroomScanner
    >>> position = [[0, 100, 0.5], [0, 0, 0], [1000, 0, 0]]  # X0(t) = (100 t + t^2 / 2, 0, 1000)
    >>> path = PolynomialTrajectory(position, [[0, 1e-3], [0, 0], [0, 0]])  # omega turns
    >>> scanner = PushbroomScanner(LineSensor(1000.0, 101, line_period=0.01), path)
    >>> img = scanner.ground_to_image([[150.0, -30.0, 0.0]])
    >>> origin, direction = scanner.rays(img.line, img.pixel)  # and back to the ground
    >>> (origin + direction * (-origin[..., 2:] / direction[..., 2:])).round(6) + 0.0
    array([[150., -30.,   0.]])
    """

    sensor: LineSensor
    trajectory: PolynomialTrajectory

    def rotation_at(self, t: ArrayLike) -> FloatArray:
        """R(t) = R_opk(t) @ R_phi(-tilt), shape (..., 3, 3): sensor frame -> object.

        A fixed attitude (version 1) gives one matrix broadcast to the shape of t.
        """
        tt = as_array(t, "t")
        att = self.trajectory.attitude
        if np.all(att[:, 1:] == 0):
            R = matrix_from_opk(att[:, 0]) @ self.sensor.mounting
            return np.broadcast_to(R, (*tt.shape, 3, 3))
        return matrix_from_opk(self.trajectory.attitude_at(tt)) @ self.sensor.mounting

    def photo_of_pixel(self, pixel: ArrayLike) -> FloatArray:
        """Image vectors (-x_h, j0 - j - y_h, -c) (..., 3) of pixel coordinates j, in
        pixels (the sensor line is x = 0 of the photo frame)."""
        j = as_array(pixel, "pixel")
        x_h, y_h = self.sensor.principal_point
        y = self.sensor.centre_pixel - j - y_h
        return np.stack(
            [np.full_like(y, -x_h), y, np.full_like(y, -self.sensor.principal_distance)],
            axis=-1,
        )

    def rays(self, line: ArrayLike, pixel: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Projection centres and object-space ray directions, each (..., 3), of image
        points given by line and pixel (broadcast against each other)."""
        ln = as_array(line, "line")
        j = as_array(pixel, "pixel")
        ln, j = np.broadcast_arrays(ln, j)
        t = ln * self.sensor.line_period
        R = self.rotation_at(t)
        # Grabmaier's eq. (2) for a line sensor: (u, v, w) = R(t) (-x_h, y - y_h, -c), y = j0 - j.
        d = np.einsum("...ij,...j->...i", R, self.photo_of_pixel(j))
        return self.trajectory.position_at(t), d

    def image_to_ground(
        self,
        line: ArrayLike,
        pixel: ArrayLike,
        height: float | HeightFunction = 0.0,
        *,
        tolerance: float = 1e-4,
        max_iterations: int = 50,
    ) -> FloatArray:
        """Ground points (..., 3) in metres of image points (line, pixel).

        Parameters
        ----------
        line, pixel : array-like, shape (...)
            Line number and pixel coordinate (broadcast).
        height : float or callable
            A plane ``Z = height`` (metres), or a DTM ``h(X, Y) -> Z`` taking and returning
            arrays; the DTM is met by fixed-point iteration on Z to ``tolerance`` metres.

        Raises
        ------
        DegenerateConfigurationError
            If a ray does not go down to the ground, or the DTM iteration does not converge
            (terrain steeper than the ray).
        """
        X0, d = self.rays(line, pixel)
        if np.any(d[..., 2] >= 0):
            raise DegenerateConfigurationError("line, pixel: a ray does not point downwards")

        def at(Z: FloatArray) -> FloatArray:
            s = (Z - X0[..., 2]) / d[..., 2]
            return X0 + s[..., None] * d

        if not callable(height):
            h = as_array(height, "height")
            return at(np.broadcast_to(h, X0.shape[:-1]))
        tol = float(as_positive(tolerance, "tolerance"))
        P = at(np.zeros(X0.shape[:-1]))
        for _ in range(int(max_iterations)):
            Z = np.asarray(height(P[..., 0], P[..., 1]), dtype=np.float64)
            P_new = at(np.broadcast_to(Z, X0.shape[:-1]))
            if np.all(np.abs(P_new[..., 2] - P[..., 2]) < tol):
                return P_new
            P = P_new
        raise DegenerateConfigurationError(
            f"height: the ray-DTM iteration did not reach {tol:g} m in {max_iterations} steps"
        )

    def ground_to_image(
        self,
        points: ArrayLike,
        *,
        tolerance: float = 1e-6,
        max_iterations: int = 20,
        initial_time: ArrayLike | None = None,
    ) -> GroundToImage:
        """Line and pixel of ground points (..., 3) by Newton iteration on the scan plane.

        Parameters
        ----------
        points : array-like, shape (..., 3)
            Object points, metres.
        tolerance : float
            Stop when the Newton step is below this many lines.
        max_iterations : int
            Points that do not converge within this are flagged (``converged`` False).
        initial_time : array-like, optional
            Starting times (s); default the direct solution of the linearised trajectory
            at t = 0 (exact for version 1, so one step confirms it), or t = 0 where the
            sensor does not move across its scan plane at t = 0.

        Returns
        -------
        GroundToImage
        """
        X_in = as_array(points, "points", (3,))
        batch = X_in.shape[:-1]
        X = X_in.reshape(-1, 3)
        tol = float(as_positive(tolerance, "tolerance")) * self.sensor.line_period
        if initial_time is None:
            try:
                t = _direct_time(self, X, np.zeros(X.shape[0]))
            except DegenerateConfigurationError:
                # Not moving across the scan plane at t = 0: Newton starts at t = 0 and
                # points it cannot solve are flagged, not raised.
                t = np.zeros(X.shape[0])
        else:
            t0 = as_array(initial_time, "initial_time")
            t = np.broadcast_to(t0, batch).reshape(-1).copy()
        iterations = np.zeros(X.shape[0], dtype=np.int64)
        active = np.ones(X.shape[0], dtype=bool)
        normal = self.sensor.mounting @ self.sensor.scan_normal  # platform frame
        att = self.trajectory.attitude
        for _ in range(int(max_iterations)):
            if not active.any():
                break
            ta, Xa = t[active], X[active]
            rate = PolynomialTrajectory._poly(att, ta, derivative=True)  # (n, 3) rad/s
            opk = PolynomialTrajectory._poly(att, ta)
            r1, dr1 = _scan_normal_and_rate(opk, rate, normal)
            D = Xa - self.trajectory.position_at(ta)
            V = self.trajectory.velocity_at(ta)
            # Collinearity x(t) = 0 of the scan plane: f(t) = n(t).(X - X0(t)), Newton step.
            f = np.sum(r1 * D, axis=-1)
            fp = np.sum(dr1 * D, axis=-1) - np.sum(r1 * V, axis=-1)
            ok = np.abs(fp) > 0
            step = np.where(ok, f / np.where(ok, fp, 1.0), 0.0)
            t[active] = ta - step
            iterations[active] += 1
            # NaN steps, and a zero derivative (no step known), are never "converged".
            still = ~(np.abs(step) < tol) | ~ok
            idx = np.flatnonzero(active)
            active[idx[~still]] = False
        return _finish(
            self, X_in, t.reshape(batch), iterations.reshape(batch), (~active).reshape(batch)
        )


def _direct_time(scanner: PushbroomScanner, X: FloatArray, t0: FloatArray) -> FloatArray:
    """Version 1's closed form around t0: ``t = t0 + n.(X - X0(t0)) / n.V(t0)``."""
    R = scanner.rotation_at(t0)
    sn = scanner.sensor.scan_normal  # (c, 0, -x_h) / norm: columns 1 and 3 of R only
    r1 = R[..., :, 0] if sn[2] == 0 else sn[0] * R[..., :, 0] + sn[2] * R[..., :, 2]
    V = scanner.trajectory.velocity_at(t0)
    den = np.sum(r1 * V, axis=-1)
    if np.any(np.abs(den) <= 1e-12 * np.linalg.norm(V, axis=-1)):
        raise DegenerateConfigurationError(
            "trajectory: the sensor moves within its scan plane, so no point is imaged once"
        )
    return t0 + np.sum(r1 * (X - scanner.trajectory.position_at(t0)), axis=-1) / den


def _finish(
    scanner: PushbroomScanner,
    X: FloatArray,
    t: FloatArray,
    iterations: NDArray[np.int64],
    converged: BoolArray,
) -> GroundToImage:
    D = X - scanner.trajectory.position_at(t)
    if np.all(scanner.trajectory.attitude[:, 1:] == 0):  # fixed attitude: one matrix
        p = D @ scanner.rotation_at(0.0)
    else:
        p = np.einsum("...ji,...j->...i", scanner.rotation_at(t), D)
    # p = R^T (X - X0): sensor-frame coordinates; Grabmaier's eq. (2) inverted: y = y_h - c p2/p3.
    c = scanner.sensor.principal_distance
    y_h = scanner.sensor.principal_point[1]
    with np.errstate(divide="ignore", invalid="ignore"):
        y = y_h - c * p[..., 1] / p[..., 2]
    return GroundToImage(
        line=t / scanner.sensor.line_period,
        pixel=scanner.sensor.centre_pixel - y,
        time=t,
        iterations=iterations,
        converged=converged,
        in_front=p[..., 2] < 0,
    )


def ground_to_image_parallel(scanner: PushbroomScanner, points: ArrayLike) -> GroundToImage:
    """Grabmaier's first push-broom version, directly: parallel projection along the flight line.

    With a straight path ``X0 + V t`` and a fixed attitude, the scan planes are parallel:
    ``t = n.(X - X0) / n.V``, then the central projection across the flight.

    Raises
    ------
    InputError
        If the trajectory is not straight with a fixed attitude.

    Examples
    --------
    >>> from photogeom.remote_sensing import (
    ...     LineSensor, PolynomialTrajectory, PushbroomScanner, ground_to_image_parallel)
    >>> path = PolynomialTrajectory.straight([0.0, 0.0, 1000.0], [100.0, 0.0, 0.0])
    >>> scanner = PushbroomScanner(LineSensor(1000.0, 101, line_period=0.01), path)
    >>> img = ground_to_image_parallel(scanner, [[50.0, 20.0, 0.0]])
    >>> img.line, img.pixel, img.iterations
    (array([50.]), array([30.]), array([0]))
    """
    if not scanner.trajectory.is_straight:
        raise InputError(
            "scanner: the direct formula needs a straight path and a fixed attitude "
            "(use PushbroomScanner.ground_to_image)"
        )
    X = as_array(points, "points", (3,))
    t = _direct_time(scanner, X, np.zeros(X.shape[:-1]))
    zeros = np.zeros(X.shape[:-1], dtype=np.int64)
    return _finish(scanner, X, t, zeros, np.ones(X.shape[:-1], dtype=bool))


def restitute_pair(
    scanner1: PushbroomScanner,
    image1: tuple[ArrayLike, ArrayLike],
    scanner2: PushbroomScanner,
    image2: tuple[ArrayLike, ArrayLike],
) -> Intersection:
    """Strict intersection (Grabmaier (ITC), eq. (4)) of the rays of two push-broom images.

    Parameters
    ----------
    scanner1, scanner2 : PushbroomScanner
        The orientations used for restitution (true ones plus errors).
    image1, image2 : (line, pixel)
        The measured image coordinates of the same points in each image, arrays (...).

    Returns
    -------
    Intersection
        Points (..., 3), the parallax vector from ray 1 to ray 2 and a per-point status.

    Examples
    --------
    >>> import numpy as np
    >>> from photogeom.remote_sensing import (
    ...     LineSensor, PolynomialTrajectory, PushbroomScanner, restitute_pair)
    >>> path = PolynomialTrajectory.straight([0.0, 0.0, 1000.0], [100.0, 0.0, 0.0])
    >>> fore = PushbroomScanner(LineSensor(1000.0, 101, np.radians(20.0), 0.01), path)
    >>> aft = PushbroomScanner(LineSensor(1000.0, 101, np.radians(-20.0), 0.01), path)
    >>> ground = [[300.0, 40.0, 15.0]]
    >>> a, b = fore.ground_to_image(ground), aft.ground_to_image(ground)
    >>> res = restitute_pair(fore, (a.line, a.pixel), aft, (b.line, b.pixel))
    >>> res.points.round(6), res.distance.round(9) + 0.0
    (array([[300.,  40.,  15.]]), array([0.]))
    """
    X1, d1 = scanner1.rays(*image1)
    X2, d2 = scanner2.rays(*image2)
    return intersect_strict(X1, d1, X2, d2)
