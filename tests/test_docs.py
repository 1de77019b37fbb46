"""The docs site renders as written: built strictly, no markdown list that became a paragraph."""

import html
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
# A list marker at a line start inside a paragraph, or the run-on forms of one.
LIST_IN_PARAGRAPH = re.compile(r"(^|\n)\s*([-*+]|\d+\.) |: - | - \*\*")


def paragraphs_with_list_markers(page: str) -> list[str]:
    """The text of each <p> of an HTML page that holds a markdown list marker."""
    out = []
    for body in re.findall(r"<p>(.*?)</p>", page, re.S):
        text = html.unescape(re.sub(r"<[^>]+>", "", body))
        if LIST_IN_PARAGRAPH.search(text):
            out.append(" ".join(text.split())[:160])
    return out


def test_the_check_finds_a_list_without_its_blank_line():
    import markdown

    broken = markdown.markdown("What the data say:\n- **one**\n- two")
    fixed = markdown.markdown("What the data say:\n\n- **one**\n- two")
    assert paragraphs_with_list_markers(broken) and not paragraphs_with_list_markers(fixed)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    from mkdocs.commands.build import build
    from mkdocs.config import load_config

    out = tmp_path_factory.mktemp("site")
    build(load_config(str(ROOT / "mkdocs.yml"), site_dir=str(out), strict=True))
    return out


def test_no_page_of_the_site_holds_a_list_that_rendered_as_a_paragraph(site):
    bad = {str(p.relative_to(site)): found for p in sorted(site.rglob("*.html"))
           if (found := paragraphs_with_list_markers(p.read_text()))}
    assert not bad, bad


def test_the_site_publishes_the_tables_csvs_and_no_build_code(site):
    assert not list(site.rglob("*.py"))
    for path in ROOT.glob("leaderboard/*/leaderboard.csv"):
        assert (site / path.relative_to(ROOT)).is_file(), path


def test_every_dated_note_is_a_page_in_the_nav(site):
    """The pre-registrations and run notes the pages cite are one click away."""
    home = (site / "index.html").read_text()
    notes = sorted(ROOT.glob("notes/*.md"))
    assert notes
    for note in notes:
        assert (site / "notes" / note.stem / "index.html").is_file(), note
        assert f'href="notes/{note.stem}/"' in home, note


def test_the_home_page_shows_a_result_and_each_scaling_page_its_figure(site):
    home = (site / "index.html").read_text()
    assert "<img" in home and "<table" in home
    for page in ROOT.glob("leaderboard/scaling/*/results.md"):
        built = site / page.relative_to(ROOT).with_suffix("") / "index.html"
        assert '<img' in built.read_text() and "results.png" in built.read_text(), page


def test_the_api_reference_names_modules_as_users_import_them_and_shows_fields(site):
    page = (site / "api" / "index.html").read_text()
    headings = [html.unescape(re.sub(r"<[^>]+>", "", h)).split()[0]
                for h in re.findall(r"<h2[^>]*>(.*?)</h2>", page, re.S)]
    modules = [h for h in headings if "." in h]
    assert modules and all(h.startswith("curious_bench.") for h in modules), modules
    assert "n_envs" in page and "buffer_episodes" in page  # TrainConfig's fields
