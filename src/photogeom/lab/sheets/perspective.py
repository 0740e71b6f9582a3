"""Sheet "perspective": any object of the lab seen through the view camera of
Grabmaier (ITC), sheet "Perspective View", eq. (1).

parameters -> scene (3-D polylines) -> view camera (projection with clipping) -> Drawing.
"""

from __future__ import annotations

from collections.abc import Mapping

from photogeom.lab.drawing import Drawing, Panel
from photogeom.lab.scenes import get_scene, scene_names
from photogeom.lab.sheets.base import Parameter, ParamValue, Sheet
from photogeom.lab.sheets.viewing import overview_panel, scene_layers, view_parameters, view_readout

__all__ = ["SHEET", "draw"]

CAPTION = (
    "A perspective view as in Grabmaier (ITC), sheet 'Perspective View', "
    "eq. (1). The camera "
    "always looks at the view point M in the middle of the object: kappa walks around the "
    "object about the vertical through M, omega raises or lowers the view (negative looks "
    "down), phi turns the picture. The projection centre O lies at the object distance D "
    "before M and the principal distance is c = s D, so D changes the amount of perspective "
    "(small D: strong convergence) while the object keeps its size in the picture. Select "
    "a parameter and hold Q (Shift+Q) to move it; W and Shift+W change the step. Turn "
    "clipping off and bring O into the object (small D) to see the false long lines of "
    "points behind the critical plane."
)


def draw(params: Mapping[str, ParamValue]) -> Drawing:
    """The overview of the chosen scene and a read-out of the view camera.

    Parameters
    ----------
    params : mapping
        Resolved parameter values (:meth:`~photogeom.lab.sheets.Sheet.resolve`).

    Returns
    -------
    Drawing

    Examples
    --------
    >>> from photogeom.lab.sheets.perspective import SHEET, draw
    >>> [panel.key for panel in draw(SHEET.resolve()).panels]
    ['overview', 'readout']
    """
    scene = get_scene(str(params["scene"]))
    overview = overview_panel(
        params, scene_layers(scene), centre=scene.centre, size=scene.size, title=scene.title
    )
    readout = Panel(
        key="readout",
        title="View camera",
        kind="readout",
        items=(view_readout(params, centre=scene.centre, size=scene.size),),
        frame=False,
    )
    return Drawing(title="Perspective view", panels=(overview, readout), caption=CAPTION)


SHEET = Sheet(
    name="perspective",
    title="Perspective view",
    summary="Any object through the view camera: M, D, s, kappa, omega (Grabmaier (ITC), eq. (1)).",
    parameters=(
        Parameter(
            "scene",
            "object",
            "buildings",
            kind="choice",
            choices=scene_names(),
            group="object",
            help="The object shown.",
        ),
        *view_parameters(),
    ),
    draw_function=draw,
    order=10,
)
