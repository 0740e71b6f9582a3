"""A griffe extension for the API reference: Sphinx roles in numpydoc docstrings as code.

numpydoc docstrings cross-reference with Sphinx roles (:func:`orient_parallelogram`,
:mod:`~photogeom.lab.scenes`); mkdocstrings renders Markdown, where they would show as
":func:" before the name. This extension (``extensions`` in mkdocs.yml) turns each role into
inline code of its target (with ``~``: the last component only, as Sphinx shows it).
"""

from __future__ import annotations

import re
from typing import Any

import griffe

_ROLE = re.compile(r":(?:py:)?(?:func|class|meth|mod|attr|data|exc|obj|const):`(~?)([^`]+)`")


def _code(match: re.Match[str]) -> str:
    short, target = match.group(1), match.group(2).strip()
    if short:
        target = target.rsplit(".", 1)[-1]
    return f"`{target}`"


def plain_roles(text: str) -> str:
    """``":func:`~a.b.c`"`` -> ``"`c`"``; any other text unchanged."""
    return _ROLE.sub(_code, text)


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring as it is loaded."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = plain_roles(obj.docstring.value)
