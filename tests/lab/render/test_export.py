"""Figures (SVG, PDF, PNG) and movies (GIF, MP4) of the sheets: the files open and hold
what was asked for."""

import re
import subprocess
import xml.etree.ElementTree as ET

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
import pytest
from PIL import Image

from photogeom.errors import InputError
from photogeom.lab.drawing import Drawing, Label, Panel, Points, Polyline, Raster, Style, Table
from photogeom.lab.render.matplotlib import figure, save, to_rgb
from photogeom.lab.render.movie import sweep_values, write_movie
from photogeom.lab.sheets import get_sheet


def probe(path) -> dict:
    """Stream facts of a video from ffmpeg's own report (``ffmpeg -i``), not from our code."""
    run = subprocess.run(
        [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-i", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    m = re.search(r"Video: (\w+).*?, (\w+)(?:\([^)]*\))?, (\d+)x(\d+).*?, ([\d.]+) fps", run.stderr)
    assert m is not None, run.stderr
    return {
        "codec": m.group(1),
        "pix_fmt": m.group(2),
        "width": int(m.group(3)),
        "height": int(m.group(4)),
        "fps": float(m.group(5)),
    }


@pytest.fixture(scope="module")
def cameras_drawing():
    return get_sheet("cameras").draw()


def every_item_drawing() -> Drawing:
    """A drawing with every kind of item and panel (rgba colours, rasters, tables)."""
    line = np.array([[0.0, 0.0], [1.0, 1.0], [np.nan, np.nan], [1.0, 0.0], [2.0, 1.0]])
    img = (np.arange(12 * 16, dtype=np.uint8).reshape(12, 16) * 3).astype(np.uint8)
    return Drawing(
        title="All items",
        caption="A caption long enough to be wrapped over more than one line " * 4,
        panels=(
            Panel(
                "plot",
                "Plot",
                "plot",
                (
                    Polyline(line, Style(color="rgba(200,0,0,0.5)", dash="dash")),
                    Points(line, Style(marker="diamond", width=0.0)),
                    Label((1.0, 0.5), "a label", anchor="center"),
                    Table(("a", "b"), (("1", "2"),)),
                ),
                x_label="x [m]",
                y_label="y [m]",
                equal_aspect=False,
            ),
            Panel("map", "Map", "map", (Raster(img, (0.0, 16.0, 0.0, 12.0)),)),
            Panel(
                "readout",
                "Read-out",
                "readout",
                (Table(("quantity", "value"), (("c", "153 mm"), ("H", "900 m")), "T"),),
            ),
        ),
    )


def test_svg_parses_and_holds_the_title(tmp_path, cameras_drawing):
    out = save(cameras_drawing, tmp_path / "cameras.svg")
    root = ET.parse(out).getroot()
    assert root.tag.endswith("svg")
    text = out.read_text()
    assert "Cameras above the object" in text  # text kept as text (svg.fonttype none)
    assert "overlap at mean height" in text and "60 %" in text  # read-out cells as text
    assert text.count("<path") > 10  # vector lines, not an embedded bitmap
    assert "<image" not in text


def test_pdf_and_png(tmp_path, cameras_drawing):
    pdf = save(cameras_drawing, tmp_path / "cameras.pdf")
    assert pdf.read_bytes()[:5] == b"%PDF-"
    png = save(cameras_drawing, tmp_path / "cameras.PNG", dpi=60)
    with Image.open(png) as im:
        assert im.format == "PNG"
        assert im.size == (800, 450)  # 13.333 x 7.5 in at 60 dpi: 16:9


def test_every_item_kind_renders(tmp_path):
    drawing = every_item_drawing()
    fig = figure(drawing)
    assert len(fig.axes) == 3
    save(drawing, tmp_path / "items.svg")
    ET.parse(tmp_path / "items.svg")


def test_no_pyplot_state_leaks(cameras_drawing):
    import matplotlib.pyplot as plt

    before = plt.get_fignums()
    figure(cameras_drawing)
    to_rgb(cameras_drawing, 64, 36)
    assert plt.get_fignums() == before


def test_unknown_extension_is_refused_with_the_valid_ones(tmp_path, cameras_drawing):
    with pytest.raises(InputError, match=r"valid extensions are \.svg, \.pdf, \.png"):
        save(cameras_drawing, tmp_path / "x.jpg")
    with pytest.raises(InputError, match="Drawing"):
        figure("not a drawing")  # type: ignore[arg-type]


@pytest.mark.parametrize("size", [(333, 187), (100, 200)])
def test_to_rgb_is_exactly_the_size_asked(cameras_drawing, size):
    img = to_rgb(cameras_drawing, *size)
    assert img.shape == (size[1], size[0], 3) and img.dtype == np.uint8
    assert img.min() < 128 < img.max()  # something drawn on white


def test_gif_has_n_frames_even_when_frames_repeat(tmp_path):
    sheet = get_sheet("perspective")
    out = write_movie(
        sheet, "view_kappa", 0.0, 60.0, 4, tmp_path / "k.gif", width=160, height=90, progress=False
    )
    frames = iio.imread(out, index=None)
    assert frames.shape == (4, 90, 160, 3)
    assert not np.array_equal(frames[0], frames[-1])
    # eye_base changes nothing without anaglyph: identical pictures, still 3 frames
    same = write_movie(
        sheet, "eye_base", 1.0, 3.0, 3, tmp_path / "same.gif", width=64, height=36, progress=False
    )
    assert iio.imread(same, index=None).shape[0] == 3


def test_mp4_has_the_frame_count_and_size_asked(tmp_path):
    sheet = get_sheet("cameras")
    out = write_movie(
        sheet,
        "cam1_phi",
        -5.0,
        5.0,
        5,
        tmp_path / "p.mp4",
        fps=10,
        width=322,
        height=182,
        progress=False,
    )
    info = probe(out)
    assert (info["width"], info["height"]) == (322, 182)
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"
    assert info["fps"] == pytest.approx(10.0)
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n == 5 and secs == pytest.approx(0.5, abs=0.05)


def test_movie_input_errors(tmp_path):
    sheet = get_sheet("perspective")
    with pytest.raises(InputError, match="even"):
        write_movie(sheet, "view_kappa", 0, 10, 2, tmp_path / "a.mp4", width=321, height=180)
    with pytest.raises(InputError, match=r"valid extensions are \.gif, \.mp4"):
        write_movie(sheet, "view_kappa", 0, 10, 2, tmp_path / "a.avi")
    with pytest.raises(InputError, match="only numbers"):
        write_movie(sheet, "scene", 0, 10, 2, tmp_path / "a.gif")
    with pytest.raises(InputError, match="frames"):
        sweep_values(sheet, "view_kappa", 0, 10, 0)
    with pytest.raises(InputError, match="outside the range"):
        sweep_values(sheet, "view_distance", 0.0, 10.0, 3)
    with pytest.raises(InputError, match="fps"):
        write_movie(sheet, "view_kappa", 0, 10, 2, tmp_path / "a.gif", fps=0.0)
    assert sweep_values(sheet, "view_kappa", 170.0, 190.0, 3) == [170.0, -180.0, -170.0]


# --- slide layout: tables fit, nothing overlaps, photos without a grid -------------------


def _drawn(drawing: Drawing):
    """The figure of a drawing after one full Agg draw, with its renderer."""
    from photogeom.lab.render._mpl_table import TableBlock

    fig = figure(drawing)
    fig.draw_without_rendering()  # layout and every artist, no pixels
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    blocks = [a for ax in fig.axes for a in ax.artists if isinstance(a, TableBlock)]
    return fig, renderer, blocks


def _overlap(a, b, tol=1.0) -> bool:
    """Boxes overlap by more than ``tol`` display pixels in both directions."""
    return min(a.x1, b.x1) - max(a.x0, b.x0) > tol and min(a.y1, b.y1) - max(a.y0, b.y0) > tol


WIDE = Table(
    ("quantity", "recovered value", "true value"),
    tuple(
        (f"a long quantity name number {k} (eq. {k + 3})", "0.86192, 1.03273, 1.15048", "ok")
        for k in range(12)
    ),
)


@pytest.mark.parametrize(
    "drawing",
    [
        pytest.param(lambda: get_sheet("restitution").draw(), id="restitution"),
        pytest.param(lambda: get_sheet("pushbroom").draw(), id="pushbroom"),
        pytest.param(
            lambda: Drawing(
                "Wide", (Panel("p", "Plot", "plot", ()), Panel("r", "R", "readout", (WIDE,)))
            ),
            id="wide-table",
        ),
    ],
)
def test_table_text_stays_in_its_cell_and_the_cell_in_its_panel(drawing):
    _fig, renderer, blocks = _drawn(drawing())
    assert blocks and all(b.cells for b in blocks)
    for block in blocks:
        panel = block.axes.get_window_extent(renderer)
        for text, cell in block.cells:
            box = text.get_window_extent(renderer)
            # 1 px of slack at 100 dpi (0.25 mm) for anti-aliasing and rounding
            assert box.x0 >= cell.x0 - 1 and box.x1 <= cell.x1 + 1, text.get_text()
            assert box.y0 >= cell.y0 - 1 and box.y1 <= cell.y1 + 1, text.get_text()
            assert cell.x0 >= panel.x0 - 1 and cell.x1 <= panel.x1 + 1
            assert cell.y0 >= panel.y0 - 1 and cell.y1 <= panel.y1 + 1
        assert block.font >= 7.0


def test_a_wide_table_wraps_its_cells_rather_than_cutting_them():
    _, _, (block,) = _drawn(
        Drawing("Wide", (Panel("p", "Plot", "plot", ()), Panel("r", "R", "readout", (WIDE,))))
    )
    texts = [t.get_text() for t, _ in block.cells]
    per_cell = [sum(c is cell for _, c in block.cells) for _, cell in block.cells]
    assert max(per_cell) > 1  # some cells wrapped at spaces onto several lines
    words = " ".join(texts).split()
    assert words.count("(eq.") == 12 and "1.15048" in words  # every word still there
    assert block.font >= 9.0  # wrapped before it would shrink below 9 points


@pytest.mark.parametrize("name", ["parallelogram"])
def test_caption_titles_and_axis_labels_do_not_overlap(name):
    fig, renderer, _ = _drawn(get_sheet(name).draw())
    caption = fig.texts[-1].get_window_extent(renderer)
    for ax in fig.axes:
        tight = ax.get_tightbbox(renderer)  # axes with ticks, tick labels, labels, title
        assert not _overlap(tight, caption), ax.get_title()
    titles = [ax.title.get_window_extent(renderer) for ax in fig.axes if ax.get_title()]
    for k, a in enumerate(titles):
        assert all(not _overlap(a, b) for b in titles[k + 1 :])
    width = fig.bbox.width
    for ax in fig.axes:  # y labels and tick labels stay on the page
        tight = ax.get_tightbbox(renderer)
        assert tight.x0 >= 0 and tight.x1 <= width + 1


def test_photos_get_no_grid_but_plots_do():
    fig, _, _ = _drawn(every_item_drawing())
    plot, raster, _ = fig.axes
    assert any(g.get_visible() for g in plot.get_xgridlines())
    assert not any(g.get_visible() for g in raster.get_xgridlines() + raster.get_ygridlines())


def test_closed_polylines_are_filled():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.0, 0.0]])
    drawing = Drawing(
        "Fill",
        (Panel("m", "Map", "map", (Polyline(square, Style(fill="rgba(255,0,0,0.5)")),)),),
    )
    (ax,) = figure(drawing).axes
    (coll,) = ax.collections
    assert coll.get_facecolor()[0] == pytest.approx([1.0, 0.0, 0.0, 0.5])


def _plot_drawing(top: float) -> Drawing:
    line = np.array([[0.0, 0.0], [1.0, top]])
    panel = Panel("p", "Plot", "plot", (Polyline(line),), "x [m]", "y [m]", equal_aspect=False)
    return Drawing("Sweep", (panel, Panel("r", "R", "readout", (Table(("a",), (("1",),)),))))


def test_movie_frames_keep_the_first_frames_layout():
    from photogeom.lab.render.matplotlib import rgb_frame

    _, first = rgb_frame(_plot_drawing(1.0), 320, 180)
    _, free = rgb_frame(_plot_drawing(123456.0), 320, 180)  # wide tick labels
    assert not np.allclose(free[0], first[0])  # laid out alone, the plot would move
    _, kept = rgb_frame(_plot_drawing(123456.0), 320, 180, first)
    assert np.allclose(kept, first)
    with pytest.raises(InputError, match="boxes"):
        figure(_plot_drawing(1.0), boxes=first[:1])
