"""Resampling (remap, the one warp and its backends) against scikit-image and OpenCV.

Conventions compared: scikit-image's transforms map (col, row) -> (x, y) with pixel centres at
integers, as ours do; ``skimage.transform.warp`` with ``mode="constant"`` reads every pixel
outside the image as ``cval``, as ours does. One difference: for order 3, scikit-image returns
``cval`` for any position outside [-1, W] x [-1, H], where we keep the tail of the cubic kernel
(the exact convolution of the cval-extended image); the comparison skips those pixels.
"""

import subprocess
import sys

import cv2
import numpy as np
import pytest
import skimage.data
import skimage.transform as skt

from photogeom.errors import InputError
from photogeom.imaging import (
    BACKENDS,
    HAVE_OPENCV,
    AffineTransform,
    BilinearTransform,
    ProjectiveTransform,
    remap,
    warp,
)

RNG = np.random.default_rng(20261212)


def reference(image, transform, output_shape=None, **options):
    """The numpy reference of :func:`warp`."""
    return warp(image, transform, output_shape, backend="numpy", **options)


def fast_warp(image, transform, output_shape=None, **options):
    """The OpenCV backend of :func:`warp`."""
    return warp(image, transform, output_shape, backend="opencv", **options)


# -- exceptions -----------------------------------------------------------------------------
def test_warp_errors():
    with pytest.raises(InputError, match="valid choices"):
        warp(np.zeros((4, 4)), AffineTransform.identity(), method="lanczos")
    with pytest.raises(InputError, match="NaN"):
        remap(np.zeros((4, 4)), [np.nan], [0.0])
    with pytest.raises(InputError, match="image"):
        reference(np.zeros(4), AffineTransform.identity())
    for fn in (reference, fast_warp):  # the reference and the OpenCV path refuse alike
        with pytest.raises(InputError, match="output_shape: expected two positive integers"):
            fn(np.zeros((4, 4)), AffineTransform.identity(), "ab")  # type: ignore[arg-type]
        with pytest.raises(InputError, match="output_shape"):
            fn(np.zeros((4, 4)), AffineTransform.identity(), (0, 4))
        with pytest.raises(InputError, match="cval: expected a finite number"):
            fn(np.zeros((4, 4)), AffineTransform.identity(), cval="white")  # type: ignore[arg-type]
        with pytest.raises(InputError, match="cval"):
            fn(np.zeros((4, 4)), AffineTransform.identity(), cval=np.inf)
        with pytest.raises(InputError, match=r"image: expected .*\(0, 4\)"):
            fn(np.zeros((0, 4)), AffineTransform.identity())


# -- resampling against skimage.transform.warp -------------------------------------------------
@pytest.fixture(scope="module")
def camera() -> np.ndarray:
    return skimage.data.camera()[::2, ::2].astype(np.float64)  # 256 x 256


@pytest.mark.parametrize(("order", "method"), [(0, "nearest"), (1, "bilinear"), (3, "bicubic")])
def test_warp_matches_skimage(camera, order, method):
    t = ProjectiveTransform.from_matrix(
        [[0.95, 0.15, 10.0], [-0.12, 1.02, -6.0], [2e-4, -3e-4, 1.0]]
    )
    theirs = skt.warp(
        camera,
        skt.ProjectiveTransform(matrix=t.matrix).inverse,
        order=order,
        mode="constant",
        cval=7.0,
        preserve_range=True,
        clip=False,  # skimage clips order 3 to the input's range by default; we do not
    )
    ours = reference(camera, t, method=method, cval=7.0)
    if order == 3:
        y, x = np.mgrid[0:256, 0:256]
        cr = t.inverse(np.stack([x, y], -1).astype(float))
        keep = np.all((cr >= -1.0) & (cr <= 256.0), axis=-1)
        assert keep.mean() > 0.8
        ours, theirs = ours[keep], theirs[keep]
    assert np.allclose(ours, theirs, atol=1e-9)  # grey levels (0..255)


def test_bicubic_kernel_matches_opencv_with_its_a(camera):
    # OpenCV's INTER_CUBIC is cubic convolution with a = -0.75 (imgproc/src/imgwarp.cpp,
    # interpolateCubic); compare inside the image, away from the 2-pixel border.
    rows, cols = np.mgrid[0:120, 0:120].astype(np.float32)
    mc = (cols * 1.7 + 30.3).astype(np.float32)
    mr = (rows * 1.3 + 40.7 + 0.2 * cols).astype(np.float32)
    ref = cv2.remap(camera.astype(np.float32), mc, mr, cv2.INTER_CUBIC)
    ours = remap(camera, mc, mr, method="bicubic", cubic_a=-0.75)
    # OpenCV quantises positions to 1/32 px: the difference is bounded by gradient / 64
    assert np.abs(ours - ref).max() < 6.0
    assert np.median(np.abs(ours - ref)) < 0.5


def test_remap_colour_and_exact_samples(camera):
    rgb = np.stack([camera, 255 - camera, camera / 2], -1)
    c = RNG.uniform(-3, 259, 500)
    r = RNG.uniform(-3, 259, 500)
    for method in ("nearest", "bilinear", "bicubic"):
        out = remap(rgb, c, r, method=method)
        assert out.shape == (500, 3)
        assert np.allclose(out[:, 0], remap(camera, c, r, method=method))
    # integer positions reproduce the pixels for every method; outside reads cval
    ci, ri = np.array([0.0, 17.0, 255.0]), np.array([3.0, 100.0, 255.0])
    for method in ("nearest", "bilinear", "bicubic"):
        got = remap(camera, ci, ri, method=method, cval=-1.0)
        assert np.allclose(got, camera[ri.astype(int), ci.astype(int)], atol=1e-12)
        assert np.all(remap(camera, [-5.0, 300.0], [10.0, 10.0], method=method, cval=-1) == -1)


def test_output_driven_identity_and_shift(camera):
    assert np.array_equal(reference(camera, BilinearTransform.identity()), camera)
    shift = AffineTransform([2.0, 1, 0, 0, 3.0, 0, 1, 0, 0, 0])  # x = c + 2, y = r + 3
    out = reference(camera, shift, output_shape=(100, 90), method="bilinear")
    assert out.shape == (100, 90)
    assert np.allclose(out[3:, 2:], camera[:97, :88])
    assert np.all(out[:3] == 0)


# -- the OpenCV fast path (backend "opencv"; "auto" when OpenCV can) --------------------------
@pytest.mark.parametrize(
    "transform",
    [
        AffineTransform([12.0, 0.9, 0.2, 0, -8.0, -0.15, 1.05, 0, 0, 0]),
        ProjectiveTransform([10.0, 0.95, 0.15, 0, -6.0, -0.12, 1.02, 0, 2e-4, -3e-4]),
        BilinearTransform([3.0, 1.02, 0.07, 4e-4, -5.0, -0.05, 0.97, -3e-4, 0, 0]),
    ],
    ids=["affine", "projective", "bilinear"],
)
def test_fast_path_agrees_with_reference(camera, transform):
    assert HAVE_OPENCV
    gradient = np.hypot(*np.gradient(camera)).max()
    for method, a in (("bilinear", -0.5), ("nearest", -0.5), ("bicubic", -0.75)):
        ref = reference(camera, transform, method=method, cval=3.0, cubic_a=a)
        got = fast_warp(camera, transform, method=method, cval=3.0, cubic_a=a)
        assert got.shape == ref.shape
        diff = np.abs(got - ref)
        if method == "nearest":
            assert np.mean(diff > 0) < 0.01  # ties and 1/32-px quantisation only
        else:
            # 1/32-px positions: error <= gradient / 64 per axis (grey levels)
            assert diff.max() <= 2.5 * gradient / 64 + 1e-3
            assert np.median(diff) < 0.5
    same = warp(camera, transform, method="bicubic")  # backend "auto", a = -0.5: reference
    assert np.array_equal(same, reference(camera, transform, method="bicubic"))


def test_backends_are_checked_and_refused_with_the_reason(camera):
    identity = AffineTransform.identity()
    with pytest.raises(InputError, match="backend: unknown value 'gpu'; valid choices are auto"):
        warp(camera, identity, backend="gpu")
    assert BACKENDS == ("auto", "numpy", "opencv")
    with pytest.raises(InputError, match=r"cubic_a = -0\.75"):
        fast_warp(camera, identity, method="bicubic")  # Keys' a = -0.5 is not OpenCV's
    with pytest.raises(InputError, match="at most 4 channels"):
        fast_warp(np.zeros((4, 4, 5)), identity)
    five = np.stack([camera] * 5, -1)[:8, :8]
    assert np.array_equal(warp(five, identity), reference(five, identity))  # auto: numpy
    assert warp(camera, identity).dtype == np.float32  # auto: OpenCV
    assert reference(camera, identity).dtype == np.float64


def test_imaging_imports_and_warps_without_opencv():
    """OpenCV is optional: imported only on the first warp that wants it."""
    code = (
        "import sys; sys.modules['cv2'] = None\n"  # an import of cv2 now fails
        "import numpy as np\n"
        "from photogeom.imaging import AffineTransform, warp\n"
        "assert 'cv2' not in [m for m in sys.modules if sys.modules[m] is not None]\n"
        "out = warp(np.eye(4), AffineTransform.identity())\n"
        "assert out.dtype == np.float64 and np.array_equal(out, np.eye(4))\n"
        "try:\n"
        "    warp(np.eye(4), AffineTransform.identity(), backend='opencv')\n"
        "except ModuleNotFoundError as exc:\n"
        "    print(exc)\n"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert "pip install opencv" in run.stdout
