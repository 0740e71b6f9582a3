"""Dense marker clouds drawn as one image (render._plotly_clouds.cloud_image): where the
markers land (checked with OpenCV's connected components), their colours, painting order,
size, and when a cloud stays SVG markers."""

from __future__ import annotations

import base64
import io

import cv2
import numpy as np
import orjson
import pytest
from PIL import Image

from photogeom.lab.drawing import Drawing, Panel, Points, Polyline, Style
from photogeom.lab.render._plotly_rasters import DENSE_MARKERS, cloud_image
from photogeom.lab.render.plotly import figure_dict, frame_payload


def decode(uri: str) -> np.ndarray:
    assert uri.startswith("data:image/png;base64,")
    raw = base64.b64decode(uri.partition(",")[2])
    return np.asarray(Image.open(io.BytesIO(raw)).convert("RGBA"))


def grid_cloud(n_side: int = 15, spacing: float = 1.0) -> np.ndarray:
    u = np.arange(n_side) * spacing
    return np.array([[x, y] for x in u for y in u], dtype=float)


def blobs(
    image: dict, pixel: tuple[float, float], y_down: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """The markers found in the image: their centres in panel units (pixel centres at
    +0.5; rows from the image's top edge, downwards or upwards as the panel's y runs) and
    their widths in pixels."""
    mask = (decode(image["source"])[:, :, 3] > 0).astype(np.uint8)
    _, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    rows = (centroids[1:, 1] + 0.5) * pixel[1]
    x = image["x"] + (centroids[1:, 0] + 0.5) * pixel[0]
    y = image["y"] + rows if y_down else image["y"] - rows
    return np.column_stack([x, y]), stats[1:, cv2.CC_STAT_WIDTH]


def test_markers_land_on_their_points_within_half_a_pixel() -> None:
    pts = grid_cloud() + np.array([0.13, -0.37])  # off the pixel grid
    pixel = (0.05, 0.05)  # a screen pixel is 0.05 units: points 20 px apart
    image, corners = cloud_image(
        [Points(pts, Style(color="#d62728", size=5, width=0))], ("x", "y"), pixel
    )
    rgba = decode(image["source"])
    height, width = rgba.shape[:2]
    assert image["sizex"] / width == pytest.approx(pixel[0])
    assert image["sizey"] / height == pytest.approx(pixel[1])
    found, widths = blobs(image, pixel)
    assert len(found) == len(pts)  # one blob per marker, none merged or lost
    nearest = np.min(np.linalg.norm(found[:, None, :] - pts[None, :, :], axis=2), axis=0)
    assert np.max(nearest) < 0.5 * pixel[0]
    # a marker of size 5 px: about 5 px across (anti-aliased edge within one pixel)
    assert np.all(np.abs(widths - 5) <= 1)
    # the corner trace spans the image, so that autorange includes it
    assert corners["x"] == pytest.approx([image["x"], image["x"] + image["sizex"]], abs=1e-9)
    assert corners["y"] == pytest.approx([image["y"] - image["sizey"], image["y"]], abs=1e-9)
    assert corners["marker"]["opacity"] == 0


def test_colours_order_and_opacity() -> None:
    cloud = grid_cloud(13)  # 169 points >= DENSE_MARKERS
    first = Points(cloud, Style(color="#1f77b4", size=6, width=0))
    # a second item on the first's first point, later in painting order: painted over it
    second = Points(cloud[:1], Style(color="#ff7f0e", size=6, width=0))
    image, _ = cloud_image([first, second], ("x", "y"), (0.05, 0.05))
    rgba = decode(image["source"])

    def at(point: np.ndarray) -> np.ndarray:
        col = int((point[0] - image["x"]) / 0.05)
        row = int((image["y"] - point[1]) / 0.05)
        return rgba[row, col]

    assert tuple(at(cloud[0])) == (0xFF, 0x7F, 0x0E, 255)
    assert tuple(at(cloud[5])) == (0x1F, 0x77, 0xB4, 255)
    assert at(cloud[0] + 0.5)[3] == 0  # between markers: transparent
    faint, _ = cloud_image(
        [Points(cloud, Style(color="#000", size=6, opacity=0.5))], ("x", "y"), (0.05, 0.05)
    )
    assert decode(faint["source"])[:, :, 3].max() == 128


def test_sparse_odd_or_named_colour_clouds_stay_svg_markers() -> None:
    pts = grid_cloud(13)
    style = Style(color="#1f77b4", marker="circle")
    assert cloud_image([Points(pts[: DENSE_MARKERS - 1], style)], ("x", "y"), (0.05, 0.05)) is None
    named = Style(color="red", marker="circle")
    assert cloud_image([Points(pts, named)], ("x", "y"), (0.05, 0.05)) is None
    cross = Style(color="#1f77b4", marker="cross")
    assert cloud_image([Points(pts, cross)], ("x", "y"), (0.05, 0.05)) is None
    nan = np.full_like(pts, np.nan)
    assert cloud_image([Points(nan, style)], ("x", "y"), (0.05, 0.05)) is None


def drawing(n: int) -> Drawing:
    rng = np.random.default_rng(7)
    items = (
        Polyline(np.array([[-3.0, 0.0], [3.0, 0.0]]), Style(color="#222222")),
        Points(rng.normal(size=(n, 2)), Style(color="#17becf", marker="circle", size=3)),
    )
    panel = Panel("cloud", "Cloud", "plot", items, x_range=(-4, 4), y_range=(-4, 4))
    return Drawing(title="t", caption="c", panels=(panel,))


def test_the_lab_draws_dense_clouds_as_images_and_notebooks_as_markers(monkeypatch) -> None:
    from photogeom.lab.render import _plotly_clouds

    encoded = []
    real_encode = _plotly_clouds.cloud_png
    monkeypatch.setattr(_plotly_clouds, "_CLOUDS", type(_plotly_clouds._CLOUDS)())
    monkeypatch.setattr(
        _plotly_clouds, "cloud_png", lambda *args: encoded.append(1) or real_encode(*args)
    )
    frame = orjson.loads(frame_payload(drawing(400)))
    images = frame["layout"]["images"]
    assert len(images) == 1 and images[0]["layer"] == "below"
    assert [t["mode"] for t in frame["data"]] == ["lines", "markers"]
    assert frame["data"][1]["marker"]["opacity"] == 0 and len(frame["data"][1]["x"]) == 2
    # the same cloud again: the same image (encoded once, one URI while it does not move)
    assert orjson.loads(frame_payload(drawing(400)))["layout"]["images"] == images
    assert len(encoded) == 1
    # the lab's page (a raster URL) draws as its frames; a notebook figure keeps markers
    assert "images" in figure_dict(drawing(400), raster_url="/api/raster/")["layout"]
    notebook = figure_dict(drawing(400))
    assert "images" not in notebook["layout"] and len(notebook["data"][1]["x"]) == 400
    svg = orjson.loads(frame_payload(drawing(400), dense_markers=None))
    assert "images" not in svg["layout"]
    sparse = orjson.loads(frame_payload(drawing(DENSE_MARKERS - 1)))
    assert "images" not in sparse["layout"]


@pytest.mark.parametrize("y_down", [False, True])
def test_a_reversed_y_axis_gets_the_cloud_where_its_points_are(y_down: bool) -> None:
    """Rows running downwards (grid_transform's panels, y_range high to low): the image's
    top edge is its lowest y and its first row is that y, so that it covers its points.
    The cloud is lopsided in y (a triangle), so a picture flipped or put beside its
    points fails."""
    pts = np.array([p for p in grid_cloud(18) if p[0] >= p[1]]) + np.array([0.21, 0.4])
    pixel = (0.05, 0.05)
    style = Style(color="#1f4e79", size=5, width=0)
    image, corners = cloud_image([Points(pts, style)], ("x", "y"), pixel, y_down=y_down)
    found, _ = blobs(image, pixel, y_down)
    assert len(found) == len(pts)
    nearest = np.min(np.linalg.norm(found[:, None, :] - pts[None, :, :], axis=2), axis=0)
    assert np.max(nearest) < 0.5 * pixel[0]
    top, bottom = sorted(corners["y"])
    assert image["y"] == pytest.approx(top if y_down else bottom, abs=1e-9)
    # the renderer tells the cloud which way the panel's rows run
    y_range = (19.0, -1.0) if y_down else (-1.0, 19.0)
    panel = Panel("p", "p", "map", (Points(pts, style),), x_range=(-1.0, 19.0), y_range=y_range)
    placed = figure_dict(Drawing(title="t", caption="c", panels=(panel,)), raster_url="/r/")
    (drawn,) = placed["layout"]["images"]
    edge = pts[:, 1].min() if y_down else pts[:, 1].max()
    assert (drawn["y"] < edge) if y_down else (drawn["y"] > edge)
