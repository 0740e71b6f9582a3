"""The documentation pages: every page is reachable from the README and the site's nav."""

import re


def test_the_readme_table_lists_every_page(project_root):
    readme = (project_root / "README.md").read_text()
    linked = set(re.findall(r"\]\((docs/[^)#]+)\)", readme))
    pages = {p.relative_to(project_root).as_posix() for p in (project_root / "docs").glob("*.md")}
    pages.discard("docs/index.md")  # the site's home page repeats the README
    assert pages <= linked, sorted(pages - linked)
    assert "docs/api/index.md" in linked


def test_the_site_nav_lists_every_page(project_root):
    nav = (project_root / "mkdocs.yml").read_text()
    docs = project_root / "docs"
    for page in sorted(docs.rglob("*.md")):
        assert page.relative_to(docs).as_posix() in nav, page


def test_the_references_cite_the_two_papers_in_full(project_root):
    text = (project_root / "docs" / "references.md").read_text()
    assert '"Exterior orientation using coplanar parallel lines"' in text
    assert "Scandinavian Conference on Image Analysis" in text and "pp. 71–78" in text
    assert "Grabmaier" in text and "ITC" in text and "MS-Excel" in text
