"""The API reference's griffe extension shows the Sphinx roles of docstrings as code."""

import importlib.util


def load_extension(project_root):
    path = project_root / "docs" / "api" / "_sphinx_roles.py"
    spec = importlib.util.spec_from_file_location("_sphinx_roles", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_roles_become_inline_code(project_root):
    plain_roles = load_extension(project_root).plain_roles
    assert plain_roles("see :func:`orient_parallelogram`.") == "see `orient_parallelogram`."
    assert plain_roles(":mod:`~photogeom.lab.scenes` and :py:class:`a.B`") == "`scenes` and `a.B`"
    assert plain_roles("``literal`` and `code` stay") == "``literal`` and `code` stay"
