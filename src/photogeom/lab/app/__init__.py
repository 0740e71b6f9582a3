"""photogeom.lab.app: the lab, a Dash app built from the sheets' declarations.

``create_app()`` returns the Dash app (its Flask server is ``app.server``);
``photogeom lab`` serves it. See docs/app.md.
"""

from photogeom.lab.app.server import DEFAULT_SHEET, create_app, default_sheet

__all__ = ["DEFAULT_SHEET", "create_app", "default_sheet"]
