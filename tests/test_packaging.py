"""What ships and what the docs point at: links and paths that exist, no file outside
the repository cited, `python -m handreach`, `--version`, py.typed, LICENSE, CITATION.cff."""
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
import yaml

import handreach

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "src" / "handreach"
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
# built by concatenation so that this file does not mention them itself
FORBIDDEN = ("SPEC" + ".md", ".." + "/shared")

LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
# a path in backticks: folders and a file name with an extension, no spaces or placeholders
CODE_PATH = re.compile(r"`((?:\.{1,2}/)?[\w.-]+(?:/[\w.-]+)+\.[A-Za-z0-9]+)`")
PLACEHOLDER = re.compile(r"^(?:[A-Z]+|runs|tmp)/")  # RUN/report.md, DIR/..., runs/...: made by commands


def inside_repository(path: Path) -> bool:
    """The path exists and lies inside the repository (a file beside it does not count)."""
    return path.exists() and path.resolve().is_relative_to(ROOT)


def repository_files() -> list[Path]:
    """Tracked and untracked-but-not-ignored files, as git sees them (read-only git)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=ROOT, capture_output=True, check=True).stdout
    return [ROOT / name for name in out.decode().split("\0") if name and (ROOT / name).is_file()]


def links_and_paths(doc: Path):
    """(line number, kind, target) of every relative link and every repository path named in ``doc``."""
    for number, line in enumerate(doc.read_text(encoding="utf-8").splitlines(), start=1):
        for target in LINK.findall(line):
            if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
                continue  # http:, mailto:, an anchor in the same page
            yield number, "link", target.split("#", 1)[0]
        for target in CODE_PATH.findall(line):
            if not PLACEHOLDER.match(target):
                yield number, "path", target


def test_the_link_and_path_finder_finds_both():
    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        doc = Path(tmp) / "x.md"
        doc.write_text("see [a](docs/a.md#part) and ![b](img/b.png \"t\") and `src/x/y.py`, `RUN/report.md`,\n"
                       "[web](https://example.org), `config.toml`, [here](#top)\n")
        assert list(links_and_paths(doc)) == [(1, "link", "docs/a.md"), (1, "link", "img/b.png"),
                                              (1, "path", "src/x/y.py")]
    assert inside_repository(ROOT / "README.md") and not inside_repository(ROOT / ".." / ROOT.name / ".." / "x")
    assert not inside_repository(ROOT.parent) and not inside_repository(ROOT / "no-such-file.md")


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_link_and_path_in_the_docs_exists(doc):
    missing = []
    for number, kind, target in links_and_paths(doc):
        # a link resolves from the page's folder (as a renderer does); a path named in
        # text may also be written from the repository root or the package (human/compare.py)
        bases = [doc.parent] if kind == "link" else [doc.parent, ROOT, PACKAGE]
        if not any(inside_repository(base / target) for base in bases):
            missing.append(f"{doc.relative_to(ROOT)}:{number}: {kind} {target}")
    assert not missing, "\n".join(missing)


def test_no_file_refers_to_files_outside_the_repository():
    offenders = []
    for path in repository_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue  # images and other binaries
        for number, line in enumerate(text.splitlines(), start=1):
            if any(word in line for word in FORBIDDEN):
                offenders.append(f"{path.relative_to(ROOT)}:{number}")
    assert not offenders, f"mentions {' or '.join(FORBIDDEN)}: " + ", ".join(offenders)


# ---- the command -------------------------------------------------------------------------

def _run(*args):
    return subprocess.run(args, capture_output=True, text=True, cwd=ROOT)


def test_python_m_handreach_is_the_handreach_command():
    console = Path(sys.executable).with_name("handreach")
    assert console.is_file(), "the handreach console script is not installed beside this python"
    by_module = _run(sys.executable, "-m", "handreach", "--help")
    by_script = _run(str(console), "--help")
    assert by_module.returncode == by_script.returncode == 0
    assert by_module.stdout == by_script.stdout and "usage: handreach" in by_module.stdout
    bad = _run(sys.executable, "-m", "handreach", "nonsense")
    assert bad.returncode == 2 and "invalid choice: 'nonsense'" in bad.stderr


def test_version_flag_prints_the_version():
    result = _run(sys.executable, "-m", "handreach", "--version")
    assert result.returncode == 0
    assert result.stdout.strip() == f"handreach {handreach.__version__}"


def test_one_version_number():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    if "version" in project.get("dynamic", []):
        dynamic = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["dynamic"]
        assert dynamic["version"] == {"attr": "handreach._version.__version__"}
    else:
        assert project["version"] == handreach.__version__
    assert re.fullmatch(r"\d+\.\d+\.\d+(?:[ab]\d+|rc\d+|\.dev\d+)?", handreach.__version__)


# ---- what ships ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """A wheel built from a copy of the sources (the working tree gets no build/ folder)."""
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md", "LICENSE"):
        shutil.copy(ROOT / name, src / name)
    shutil.copytree(ROOT / "src" / "handreach", src / "src" / "handreach",
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = tmp_path_factory.mktemp("wheel")
    result = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                             "--no-index", "-q", "-w", str(out), str(src)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    (path,) = out.glob("handreach-*.whl")
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
        metadata = z.read(next(n for n in names if n.endswith(".dist-info/METADATA"))).decode()
    return names, metadata


def test_wheel_ships_py_typed_and_license(wheel):
    names, metadata = wheel
    assert "handreach/py.typed" in names  # PEP 561: the package's annotations are for type checkers
    assert any(n.endswith(".dist-info/licenses/LICENSE") or n.endswith(".dist-info/LICENSE") for n in names)
    assert f"\nVersion: {handreach.__version__}\n" in metadata
    assert "handreach/api.py" in names and "handreach/__main__.py" in names
    assert not [n for n in names if "__pycache__" in n or n.endswith((".nbi", ".nbc", ".pyc"))]


def test_py_typed_is_in_the_package():
    assert (Path(handreach.__file__).parent / "py.typed").is_file()


# ---- license and citation ------------------------------------------------------------------

def test_license_is_mit_for_the_handreach_authors():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License\n")
    assert re.search(r"^Copyright \(c\) \d{4} the handreach authors$", text, re.M)
    assert "THE SOFTWARE IS PROVIDED \"AS IS\", WITHOUT WARRANTY OF ANY KIND" in text


def test_citation_cites_the_software_and_the_paper():
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    for key in ("cff-version", "message", "title", "authors", "type"):
        assert key in cff, f"CITATION.cff: required key {key} missing"
    assert cff["type"] == "software" and cff["version"] == handreach.__version__ and cff["license"] == "MIT"
    assert all(isinstance(a, dict) and ("name" in a or "family-names" in a) for a in cff["authors"])
    (paper,) = [r for r in cff["references"] if r["type"] in ("conference-paper", "article")]
    # the title as README.md gives it, and the authors in the paper's order
    readme_title = re.search(r"\*(Hand Reaching Movement[^*]+)\*", (ROOT / "README.md").read_text()).group(1)
    assert paper["title"] == readme_title
    assert [a["family-names"] for a in paper["authors"]] == ["Shibata", "Sugisaka", "Ito"]
    assert isinstance(paper["year"], int) and 1999 <= paper["year"] <= 2002  # it cites work of 2000
