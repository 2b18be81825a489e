"""The documentation site builds with `mkdocs build --strict`, and its API
reference is generated from the docstrings."""
import re
import subprocess
import sys
from html.parser import HTMLParser
from pathlib import Path

import pytest
import yaml

from handreach import api

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
                            cwd=ROOT, capture_output=True, text=True)
    log = result.stdout + result.stderr
    if "No module named mkdocs" in log:
        pytest.fail("mkdocs is not installed: pip install -e '.[docs]'")
    assert result.returncode == 0, log[-4000:]
    assert not [line for line in log.splitlines() if line.startswith(("WARNING", "ERROR"))], log[-4000:]
    return out


class _TextOf(HTMLParser):
    """The text a reader sees: character data, not tags or attributes."""

    def __init__(self):
        super().__init__()
        self.parts = []

    def handle_data(self, data):
        self.parts.append(data)


def _text(page: Path) -> str:
    parser = _TextOf()
    parser.feed(page.read_text(encoding="utf-8"))
    return re.sub(r"\s+", " ", " ".join(parser.parts))


def test_site_builds_strict_with_every_page(site):
    nav_pages = []

    def walk(items):
        for item in items:
            for value in item.values() if isinstance(item, dict) else [item]:
                walk(value) if isinstance(value, list) else nav_pages.append(value)

    walk(yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))["nav"])
    for page in nav_pages:
        built = site / (page[:-len("index.md")] if page.endswith("index.md") else page[:-3] + "/") / "index.html"
        assert built.is_file(), f"{page} was not built"
    # every markdown file of docs/ is in the nav (strict mode also fails on an omitted one)
    assert sorted(nav_pages) == sorted(str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md"))


def test_api_reference_is_generated_from_the_docstrings(site):
    text = _text(site / "api" / "index.html")
    for name in ("train", "evaluate", "Run", "Evaluation", "Table"):
        assert name in api.__all__
        first_line = getattr(api, name).__doc__.strip().splitlines()[0]
        first_line = re.sub(r"\[`?([^\]`]+)`?\]\[[\w.]+\]", r"\1", first_line)  # [`x`][target]: a link
        words = re.sub(r"\s|`", "", first_line)  # tags split "``out``." into "out ."
        assert words in re.sub(r"\s", "", text), name
    # numpy-style sections became tables, not raw text
    assert "Parameters: Name Type Description Default" in text
    assert "Parameters ----------" not in text
    # cross-references became links, not Sphinx roles printed as text
    assert not re.search(r":(func|class|meth):", text)
    assert 'href="#handreach.api.evaluate"' in (site / "api" / "index.html").read_text(encoding="utf-8")


def test_other_reference_pages_have_their_classes(site):
    assert "Config" in _text(site / "api" / "config" / "index.html")
    assert "HandReachEnv" in _text(site / "api" / "envs" / "index.html")
    assert "reach" in _text(site / "api" / "policy" / "index.html")


class _Headings(HTMLParser):
    """The visible text of every h2 heading and the tables' cells of a page."""

    def __init__(self):
        super().__init__()
        self.h2, self.cells, self._in_h2, self._in_cell = {}, [], None, False

    def handle_starttag(self, tag, attrs):
        if tag == "h2":
            self._in_h2 = dict(attrs).get("id", "")
            self.h2[self._in_h2] = ""
        elif tag in ("td", "th"):
            self._in_cell = True
            self.cells.append("")
        elif tag == "a" and self._in_h2 is not None and "headerlink" in (dict(attrs).get("class") or ""):
            self._in_h2 = None   # the permalink's ¶ is not the heading's text

    def handle_endtag(self, tag):
        if tag == "h2":
            self._in_h2 = None
        elif tag in ("td", "th"):
            self._in_cell = False

    def handle_data(self, data):
        if self._in_h2 is not None:
            self.h2[self._in_h2] += data
        if self._in_cell:
            self.cells[-1] += data


def test_the_environment_page_shows_its_spaces_as_tables_under_a_short_heading(site):
    page = (site / "api" / "envs" / "index.html").read_text(encoding="utf-8")
    parsed = _Headings()
    parsed.feed(page)
    assert page.count("<table>") >= 3                  # the action space and both observation spaces
    assert not re.search(r"^\s*=====", _text(site / "api" / "envs" / "index.html"), re.M)
    assert "=====" not in page                         # no reStructuredText table left as text
    assert "shoulder torque" in parsed.cells and "55-64" in parsed.cells
    # The class's heading is its name; the signature sits in its own block below it.
    assert parsed.h2["handreach.rl.hand_reach.HandReachEnv"].strip() == "HandReachEnv"
    assert 'class="doc-signature' in page


def test_the_site_uses_a_theme_whose_navigation_is_a_sidebar():
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    assert config["theme"]["name"] == "material"
    assert "navigation.tabs" not in config["theme"].get("features", [])   # tabs would be the top bar again
