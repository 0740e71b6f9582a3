"""The layout rules of the package, checked on its source (CONTRIBUTING.md, "Layout").

- no function over 80 lines and no module over 600 lines in src/ (the C kernel aside);
- no private name or private module imported across a package border;
- text that users read cites the papers, never our internal documents;
- the code is laid out by the formatter (no ``fmt: skip`` / ``fmt: off``).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "photogeom"
MODULES = sorted(SRC.rglob("*.py"))
MAX_FUNCTION_LINES = 80
MAX_MODULE_LINES = 600


def _rel(path: Path) -> str:
    return str(path.relative_to(SRC.parent))


def _package_of(module: str) -> str:
    """The package a dotted module belongs to, at the depth where packages are borders:
    photogeom.lab.sheets.cameras -> photogeom.lab.sheets, photogeom.core.camera ->
    photogeom.core, photogeom.geodesy -> photogeom."""
    parts = module.split(".")
    path = SRC.parent.joinpath(*parts)
    while len(parts) > 1 and not (path / "__init__.py").exists():
        parts, path = parts[:-1], path.parent
    return ".".join(parts)


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def test_the_source_tree_is_found() -> None:
    assert len(MODULES) > 50


@pytest.mark.parametrize("path", MODULES, ids=_rel)
def test_modules_and_functions_are_short(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    n_lines = len(text.splitlines())
    assert n_lines <= MAX_MODULE_LINES, f"{_rel(path)} has {n_lines} lines"
    long = [
        f"{node.name} ({node.end_lineno - node.lineno + 1} lines, line {node.lineno})"
        for node in ast.walk(ast.parse(text))
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef)
        and node.end_lineno is not None
        and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES
    ]
    assert not long, f"{_rel(path)}: functions over {MAX_FUNCTION_LINES} lines: {long}"


def _imports(tree: ast.AST) -> list[tuple[str, list[str]]]:
    found: list[tuple[str, list[str]]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.module, [a.name for a in node.names]))
        elif isinstance(node, ast.Import):
            found.extend((a.name, []) for a in node.names)
    return found


def _private_owners(module: str, names: list[str]) -> list[tuple[str, str]]:
    """(imported private thing, the package that owns it) for one import statement."""
    parts = module.split(".")
    owners = []
    for i, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            owners.append((module, ".".join(parts[:i])))  # a private module of that package
            break
    owners += [
        (f"{module}.{name}", _package_of(module))
        for name in names
        if name.startswith("_") and not name.startswith("__")
    ]
    return owners


@pytest.mark.parametrize("path", MODULES, ids=_rel)
def test_no_private_name_crosses_a_package_border(path: Path) -> None:
    here = _package_of(_module_name(path))
    crossing = [
        f"{target} (private to {owner})"
        for module, names in _imports(ast.parse(path.read_text(encoding="utf-8")))
        if module.startswith("photogeom")
        for target, owner in _private_owners(module, names)
        if not (here == owner or here.startswith(owner + "."))
    ]
    assert not crossing, f"{_rel(path)} imports private names of other packages: {crossing}"


# "seed 001", "the seed's figure", "seed eq. 5", "as in the seed" (a random seed is fine)
_INTERNAL = re.compile(
    r"seed(?:'s| eq| 00| file| paper)|(?:the|of|a) seed\b|\bseeds?/|DESIGN\.md|STYLE\.md",
    re.IGNORECASE,
)


@pytest.mark.parametrize(
    "path", sorted(p for p in SRC.rglob("*") if p.suffix in {".py", ".js", ".css", ".c"}), ids=_rel
)
def test_user_text_cites_the_papers_not_internal_documents(path: Path) -> None:
    hits = [
        f"line {k}: {line.strip()[:80]}"
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1)
        if _INTERNAL.search(line)
    ]
    assert not hits, f"{_rel(path)} names internal documents: {hits}"


@pytest.mark.parametrize("path", MODULES, ids=_rel)
def test_the_formatter_lays_out_the_code(path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    assert "fmt: skip" not in text and "fmt: off" not in text, _rel(path)
