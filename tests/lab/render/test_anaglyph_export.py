"""Anaglyph mode in ``photogeom animate`` and ``photogeom render``: for every sheet with an
``anaglyph`` parameter, the exported pictures hold both eyes' line colours (red and cyan,
:data:`photogeom.lab.sheets.viewing.ANAGLYPH_RIGHT` / ``ANAGLYPH_LEFT``) on white.

Colours are classified by hue, not matched exactly: lines are antialiased against white
(pure red blends to (255, v, v), pure cyan to (v, 255, 255)) and a GIF's 256-colour palette
moves them further (cyan came out as (77, 224, 225) in one frame). The thresholds keep the
sheets' ordinary colours out: matplotlib's red #d62728 (R = 214) and cyan #17becf
(G = 190) are not counted as anaglyph colours.
"""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from photogeom.cli import main
from photogeom.lab.sheets import all_sheets
from photogeom.lab.sheets.viewing import ANAGLYPH_LEFT, ANAGLYPH_RIGHT

ANAGLYPH_SHEETS = [s.name for s in all_sheets() if any(p.name == "anaglyph" for p in s.parameters)]
#: ``animate`` on a subset: all nine sheets took about 50 s of CPU (over 2 min on the
#: shared machine), and every sheet's overview goes through the same
#: ``viewing.overview_panel`` anaglyph path; these four cover the restitution sheet of
#: issue 4, a push-broom sheet, the stereo pair (raster panels beside the overview) and
#: the fastest sheet. ``render`` runs on every anaglyph sheet.
ANIMATE_SHEETS = [
    n for n in ("geocentric", "restitution", "pushbroom", "stereo_pair") if n in ANAGLYPH_SHEETS
]
#: Sheet options that only save time (the orbit's land-mask contours).
FAST = {"orbit": ["--set", "coastlines=off"]}
#: Small frames keep the test fast. Where the two eyes' pictures coincide (eye base 2 %,
#: points near the view's centre M) the renderers draw red over cyan; at 320 x 180 that
#: hid the cyan of the 2 % frame completely on some sheets, and at 480 x 270 on pushbroom
#: once its image strips' ranges became steady (0 cyan pixels; 147 at 560 x 315).
SIZE = "560x315"
#: Pixels of each colour a picture must hold (a drawn line is hundreds of pixels long).
MIN_PIXELS = 20


def test_the_anaglyph_colours_are_red_and_cyan() -> None:
    assert ANAGLYPH_RIGHT.lower() == "#ff0000" and ANAGLYPH_LEFT.lower() == "#00ffff"
    assert len(ANAGLYPH_SHEETS) >= 5  # the lab's 3-D sheets; a lost parameter shows here
    assert len(ANIMATE_SHEETS) == 4


def colour_counts(image: np.ndarray) -> tuple[int, int, float]:
    """(red pixels, cyan pixels, share of white pixels) of an (H, W, 3 or 4) uint8 image."""
    rgb = image[..., :3].astype(np.int64)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    grey_pair = np.abs(g - b) <= 25  # G = B for both pure colours on white
    red = (r >= 230) & (r - g >= 60) & (r - b >= 60) & grey_pair
    cyan = (g >= 200) & (b >= 200) & (g - r >= 40) & (b - r >= 40) & grey_pair
    white = (r >= 250) & (g >= 250) & (b >= 250)
    return int(red.sum()), int(cyan.sum()), float(white.mean())


def test_colour_classification_on_synthetic_lines() -> None:
    # The classifier itself: antialiased pure colours count, the ordinary palette does not.
    img = np.full((4, 6, 3), 255, np.uint8)
    img[0, :3] = [(255, 0, 0), (255, 120, 120), (255, 190, 190)]
    img[1, :3] = [(0, 255, 255), (77, 224, 225), (155, 218, 213)]
    img[2, :3] = [(214, 39, 40), (23, 190, 207), (31, 119, 180)]  # tab red, cyan, blue
    red, cyan, white = colour_counts(img)
    assert (red, cyan) == (3, 3)
    assert white == pytest.approx(15 / 24)


def check_picture(image: np.ndarray, what: str) -> None:
    red, cyan, white = colour_counts(image)
    assert red >= MIN_PIXELS, f"{what}: {red} red pixels"
    assert cyan >= MIN_PIXELS, f"{what}: {cyan} cyan pixels"
    assert white >= 0.4, f"{what}: background {white:.0%} white"  # the rest is the page
    # White is the background: the commonest colour of the picture.
    flat = image[..., :3].reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    assert np.all(colours[np.argmax(counts)] >= 250), f"{what}: background not white"


@pytest.mark.parametrize("name", ANIMATE_SHEETS)
def test_animate_with_anaglyph_gives_red_and_cyan_frames(
    name: str, tmp_path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / f"{name}.gif"
    extra = FAST.get(name, [])
    argv = [
        "animate",
        name,
        "--param",
        "eye_base",
        "--from",
        "2",
        "--to",
        "8",
        "--frames",
        "3",
        "--set",
        "anaglyph=on",
        *extra,
        "--size",
        SIZE,
        "--out",
        str(out),
        "--quiet",
    ]
    code = main(argv)
    _, err = capsys.readouterr()
    assert code == 0, err
    frames = iio.imread(out, index=None)
    width, height = (int(v) for v in SIZE.split("x"))
    assert frames.shape[:3] == (3, height, width)
    for i, frame in enumerate(frames):
        check_picture(frame, f"{name} frame {i}")
    # The eye base moves the two pictures apart: the frames differ.
    assert not np.array_equal(frames[0], frames[2])


@pytest.mark.parametrize("name", ANAGLYPH_SHEETS)
def test_render_with_anaglyph_gives_a_red_and_cyan_png(
    name: str, tmp_path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / f"{name}.png"
    extra = FAST.get(name, [])
    code = main(["render", name, "--set", "anaglyph=on", *extra, "--out", str(out), "--dpi", "40"])
    _, err = capsys.readouterr()
    assert code == 0, err
    image = iio.imread(out)
    assert image.ndim == 3 and image.shape[1] > image.shape[0]  # 16:9
    check_picture(image, f"{name} render")
    if name != "stereo_pair":
        return
    # The stereo pair also shows the real images' anaglyph (a raster, in both modes): the
    # lines' colours must come on top of it with the overview's anaglyph mode.
    plain = tmp_path / f"{name}_plain.png"
    assert main(["render", name, "--set", "anaglyph=off", "--out", str(plain), "--dpi", "40"]) == 0
    red_on, cyan_on, _ = colour_counts(image)
    red_off, cyan_off, _ = colour_counts(iio.imread(plain))
    assert red_on >= red_off + MIN_PIXELS and cyan_on >= cyan_off + MIN_PIXELS, (
        f"{name}: red {red_off} -> {red_on}, cyan {cyan_off} -> {cyan_on}"
    )
