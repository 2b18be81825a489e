"""The documentation site builds with `mkdocs build --strict`, and its API
reference is generated from the docstrings."""
import json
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


# ---- what a reader sees: tables and code inside their boxes ------------------------------------

EXTRA_CSS = "stylesheets/extra.css"


def _rules(css: str) -> dict:
    """{selector: declarations} of a stylesheet without nesting (comments dropped, spaces squeezed)."""
    css = re.sub(r"/\*.*?\*/", "", css, flags=re.S)
    return {" ".join(sel.split()): " ".join(body.split()) for sels, body in re.findall(r"([^{}]+)\{([^}]*)\}", css)
            for sel in sels.split(",")}


def test_the_site_s_stylesheet_keeps_tables_and_code_in_their_box(site):
    config = yaml.safe_load((ROOT / "mkdocs.yml").read_text(encoding="utf-8"))
    assert EXTRA_CSS in config.get("extra_css", [])
    rules = _rules((site / EXTRA_CSS).read_text(encoding="utf-8"))
    table = rules[".md-typeset table:not([class])"]
    assert "display: block" in table and "overflow-x: auto" in table and "max-width: 100%" in table
    code_in_cell = rules[".md-typeset table:not([class]) code"]
    assert "word-break: normal" in code_in_cell and "overflow-wrap: normal" in code_in_cell
    assert "overflow-x: auto" in rules[".md-typeset pre > code"]
    for page in ("index.html", "baselines/index.html", "results/learners/ppo_confirmation/index.html"):
        assert re.search(r'<link[^>]+href="[./]*' + re.escape(EXTRA_CSS), (site / page).read_text(encoding="utf-8")), page


def test_every_table_has_a_header_row(site):
    """A Markdown table written with an empty first row (``| | |``) shows an empty grey bar."""
    for page in sorted(site.rglob("*.html")):
        for head in re.findall(r"<thead>(.*?)</thead>", page.read_text(encoding="utf-8"), re.S):
            cells = [re.sub(r"<[^>]+>|\s", "", c) for c in re.findall(r"<th[^>]*>(.*?)</th>", head, re.S)]
            assert any(cells), (page.relative_to(site), head[:200])


# Runs in the page: each table (its own scroll box or the nearest ancestor that scrolls sideways, and
# whether it is cut: wider than that box with nothing to scroll it), each code cell broken over lines,
# each code block (pre > code) wider than its box.
SITE_LAYOUT_JS = """(() => {
  const scrolls = el => ['auto', 'scroll'].includes(getComputedStyle(el).overflowX);
  const lines = el => { const r = document.createRange(); r.selectNodeContents(el);
    return new Set(Array.from(r.getClientRects()).map(b => Math.round(b.top))).size; };
  const article = document.querySelector('article');
  return JSON.stringify({
    view: document.documentElement.clientWidth, page: document.documentElement.scrollWidth,
    tables: Array.from(article.querySelectorAll('table')).map(t => {
      let box = t; while (box !== article && !scrolls(box)) box = box.parentElement;
      const container = t.parentElement;
      return {head: t.querySelector('tr').textContent.trim().replace(/\\s+/g, ' '), width: t.scrollWidth,
              container: container.clientWidth, scrolls: box !== article, box: box.clientWidth,
              broken_code: Array.from(t.querySelectorAll('td code')).filter(c => lines(c) > 1).map(c => c.textContent)};
    }),
    code: Array.from(article.querySelectorAll('pre > code')).map(c => ({
      start: c.textContent.slice(0, 40), width: c.scrollWidth, box: c.clientWidth, scrolls: scrolls(c)}))});
})()"""


WIDTHS = (1200, 1700)     # px: a laptop's, a wide screen's
# After a resize: two animation frames, so that the page's own resize handlers (and what they
# schedule for the next frame) have run before SITE_LAYOUT_JS reads the layout.
NEXT_FRAMES = "new Promise(done => requestAnimationFrame(() => requestAnimationFrame(done)))"


def site_layouts(site: Path, pages, profile: Path) -> dict:
    """{width: {page: SITE_LAYOUT_JS's answer}} for each width of WIDTHS and each page, in one headless
    Chromium. Loading a page is most of the time, so each page is loaded once and measured at both
    widths, the viewport resized in between, and the next page is loaded at the width this one ended
    at (one resize a page). A page's answers do not depend on the width it was loaded at: for each of
    the site's 108 pages when this was written, they were those of a page loaded at that width, with
    either width first (benchmarks/README.md, "Third pass")."""
    from test_report_browser import Browser
    browser = Browser(profile)
    seen = {width: {} for width in WIDTHS}
    order = list(WIDTHS)

    def resize(width):
        browser.call("Emulation.setDeviceMetricsOverride", width=width, height=900, deviceScaleFactor=1, mobile=False)

    try:
        browser.call("Page.enable")
        resize(order[0])
        for page in pages:
            browser.events.clear()
            browser.call("Page.navigate", url=(site / page).resolve().as_uri())
            browser.wait_for("Page.loadEventFired")
            for i, width in enumerate(order):
                if i:
                    resize(width)
                    browser.call("Runtime.evaluate", expression=NEXT_FRAMES, awaitPromise=True)
                answer = browser.call("Runtime.evaluate", expression=SITE_LAYOUT_JS, returnByValue=True)
                seen[width][page] = json.loads(answer["result"]["value"])
            order.reverse()
    finally:
        browser.quit()
    return seen


@pytest.fixture(scope="module")
def layouts(site, tmp_path_factory):
    """Every page of the built site measured at each width of WIDTHS (site_layouts), for the two
    tests below."""
    from test_report_browser import _need_chromium
    _need_chromium()
    pages = sorted(str(p.relative_to(site)) for p in site.rglob("index.html")
                   if p.parent.name not in ("404", "search"))
    return site_layouts(site, pages, tmp_path_factory.mktemp("chromium") / "profile")


PPO_TABLE = "results/learners/ppo_confirmation/index.html"
BASELINES = "baselines/index.html"


@pytest.mark.parametrize("width", WIDTHS)
def test_no_table_or_code_block_is_cut_at_a_laptop_s_or_a_wide_screen_s_width(layouts, width):
    """In headless Chromium, on every page: the page never scrolls sideways, and a table wider than its
    container scrolls inside a box of its own (none is cut), a code block likewise; no folder name in a
    table breaks over two lines. The two pages the review saw cut: the PPO confirmation's table fits
    whole at 1200 px, and the Baselines page's first code block at 1700 px."""
    seen = layouts[width]
    for page, layout in seen.items():
        assert layout["page"] <= layout["view"], (page, width)
        for table in layout["tables"]:
            assert table["width"] <= table["container"] or table["scrolls"], (page, width, table)
            assert table["broken_code"] == [], (page, width, table["head"])
        for code in layout["code"]:
            assert code["width"] <= code["box"] or code["scrolls"], (page, width, code)
    ppo = seen[PPO_TABLE]["tables"][0]
    assert ppo["head"].startswith("condition") and "mean time" in ppo["head"]
    if width == 1200:
        assert ppo["width"] <= ppo["box"], ppo   # every column in view, "mean time [s]" included
    if width == 1700:
        first = seen[BASELINES]["code"][0]
        assert first["start"].startswith("import gymnasium") and first["width"] <= first["box"], first
