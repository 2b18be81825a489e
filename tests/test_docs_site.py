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
