"""The set-up scripts say what they do before each long step, and end by saying what to type next.

Each script runs for real, in a copy of scripts/ in a temporary folder, against fakes on PATH that
record when they are called: ``python3`` (its venv's ``python``, ``pip`` and ``handreach`` write one
line each to the same output), ``apt-get``. So the order checked is the order a reader sees.
"""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

# The venv's python: pip and the version probe answer in one line each, as markers.
FAKE_VENV_PYTHON = """#!/bin/bash
if [ "$1 $2" = "-m pip" ]; then shift 2; echo "PIP $*"; exit 0; fi
if [ "$1" = "-c" ]; then echo "9.9.9"; exit 0; fi
echo "unexpected: python $*" >&2; exit 1
"""
FAKE_PYTHON3 = """#!/bin/bash
if [ "$1" = "-c" ]; then exit 0; fi                  # the version check: >= 3.11
if [ "$1" = "--version" ]; then echo "Python 3.11.99"; exit 0; fi
if [ "$1 $2 $3" = "-m venv .venv" ]; then
    mkdir -p .venv/bin
    cp "$(dirname "$0")/venv-python" .venv/bin/python
    printf '#!/bin/bash\\necho "HANDREACH $*"\\nexit ${FAKE_HANDREACH_EXIT:-0}\\n' > .venv/bin/handreach
    chmod +x .venv/bin/python .venv/bin/handreach
    echo "VENV"; exit 0
fi
echo "unexpected: python3 $*" >&2; exit 1
"""
FAKE_APT_GET = """#!/bin/bash
case "$1 $2" in
  "update "*) echo "APT-UPDATE" ;;
  "install -s") printf 'Inst libfoo (1.0 Debian:13)\\nInst libbar [0.9] (1.0 Debian:13)\\nInst chromium (2 Debian:13)\\nConf chromium\\n' ;;
  "install -y") echo "APT-INSTALL $*" ;;
  *) echo "unexpected: apt-get $*" >&2; exit 1 ;;
esac
"""


def _executable(path: Path, text: str):
    path.write_text(text)
    path.chmod(0o755)


@pytest.fixture
def tree(tmp_path):
    """A folder with a copy of scripts/ and a bin/ of fakes to put first on PATH."""
    shutil.copytree(ROOT / "scripts", tmp_path / "repo" / "scripts")
    fakes = tmp_path / "bin"
    fakes.mkdir()
    _executable(fakes / "python3", FAKE_PYTHON3)
    _executable(fakes / "venv-python", FAKE_VENV_PYTHON)
    _executable(fakes / "apt-get", FAKE_APT_GET)
    return tmp_path / "repo", fakes


def _run(script: str, tree, *args, **env):
    repo, fakes = tree
    environ = {k: v for k, v in os.environ.items() if k not in ("CI", "HANDREACH_SETUP_CALLER")}
    environ.update(PATH=f"{fakes}{os.pathsep}{environ.get('PATH', '')}", **env)
    # stdout a pipe, as in CI: pip is told to draw no progress bars
    return subprocess.run(["bash", str(repo / script), *args], cwd=repo, env=environ, capture_output=True,
                          text=True, timeout=60, stdin=subprocess.DEVNULL)


def _lines(result):
    assert result.stderr == "", result.stderr
    return result.stdout.splitlines()


def test_setup_venv_says_what_it_installs_before_pip_runs_and_ends_with_the_activation(tree):
    lines = _lines(_run("scripts/setup-venv.sh", tree, "test,sb3", "-c", "scripts/constraints.txt"))
    assert lines == [
        "setup-venv: creating .venv with Python 3.11.99 (a few seconds)",
        "VENV",
        "setup-venv: upgrading pip in .venv (a few seconds)",
        "PIP install --progress-bar off --upgrade pip",
        "setup-venv: installing handreach and its extras test,sb3 into .venv (about 4 minutes the first time: "
        "torch, ray and the others are large; seconds once installed)",
        "PIP install --progress-bar off -e .[test,sb3] -c scripts/constraints.txt",
        "setup-venv: .venv holds handreach 9.9.9",
        "To use its commands (handreach, python experiments/..., pytest) in this shell, type:",
        "source .venv/bin/activate",
    ]


def test_setup_venv_without_extras_and_with_a_venv_already_there(tree):
    assert _run("scripts/setup-venv.sh", tree).returncode == 0
    lines = _lines(_run("scripts/setup-venv.sh", tree))
    assert lines[0] == "VENV"   # no "creating" line: it was there
    assert lines[3].startswith("setup-venv: installing handreach into .venv (about 2 minutes the first time")
    assert lines[4] == "PIP install --progress-bar off -e ."
    assert lines[-1] == "source .venv/bin/activate"


def test_setup_venv_stops_on_an_old_python(tree):
    repo, fakes = tree
    text = (fakes / "python3").read_text().replace('if [ "$1" = "-c" ]; then exit 0; fi', 'if [ "$1" = "-c" ]; then exit 1; fi')
    _executable(fakes / "python3", text)
    result = _run("scripts/setup-venv.sh", tree)
    assert result.returncode == 1 and result.stdout == ""
    assert result.stderr == "setup-venv: handreach needs python3 >= 3.11; python3 here is Python 3.11.99\n"


def test_reproduce_announces_the_compile_and_ends_with_the_activation(tree):
    lines = _lines(_run("scripts/reproduce.sh", tree, "--seed", "1"))
    assert "PIP install --progress-bar off -e ." in lines
    assert "source .venv/bin/activate" not in lines[:-1]   # setup-venv's own line is left to the end
    compile_notice = next(i for i, line in enumerate(lines) if line.startswith("reproduce: compiling the numba kernels"))
    assert lines[compile_notice + 1] == "HANDREACH reproduce --seed 1"
    assert lines[-2:] == ["To use handreach's commands (handreach figures, handreach compare, ...) in this shell, type:",
                          "source .venv/bin/activate"]


def test_reproduce_passes_on_a_failure_of_handreach(tree):
    result = _run("scripts/reproduce.sh", tree, FAKE_HANDREACH_EXIT="3")
    assert result.returncode == 3
    assert result.stdout.splitlines()[-1] == "HANDREACH reproduce"


def test_install_browser_says_what_and_why_before_apt_get(tree, tmp_path):
    if os.geteuid() != 0:
        pytest.skip("the fake apt-get stands in for root's; not root here, the script would call sudo")
    result = _run("scripts/install-browser.sh", tree, HANDREACH_CHROMIUM=str(tmp_path / "no-chromium"))
    assert _lines(result) == [
        "install-browser: Debian's chromium and chromium-driver, for the report's browser test "
        "(tests/test_report_browser.py opens report.html in a headless Chromium); first apt-get update (seconds)",
        "APT-UPDATE",
        "install-browser: apt-get installs 2 packages (chromium, its driver and their libraries) and upgrades "
        "1 that they need newer versions of (about a minute or two)",
        "APT-INSTALL install -y chromium chromium-driver",
    ]


def test_install_browser_without_apt_get_says_the_tests_will_skip(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    run = dict(cwd=ROOT, capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    env = dict(PATH=str(empty), HANDREACH_CHROMIUM=str(tmp_path / "no-chromium"))
    bash = shutil.which("bash")
    result = subprocess.run([bash, "scripts/install-browser.sh"], env=env, **run)
    assert result.returncode == 0 and result.stderr == ""
    assert result.stdout == ("install-browser: no apt-get on this machine: not installing Chromium; the browser tests "
                             "(tests/test_report_browser.py) will be skipped, the reason listed at the end of the run\n")
    # in CI the browser test needs it: a failure now, not a skip
    result = subprocess.run([bash, "scripts/install-browser.sh"], env=dict(env, CI="true"), **run)
    assert result.returncode == 1 and result.stdout == ""
    assert result.stderr == ("install-browser: no apt-get on this machine: cannot install Chromium, which CI needs: "
                             "the browser tests will fail\n")


def test_test_sh_lists_skip_reasons_and_installs_the_tutorial_extra():
    text = (ROOT / "scripts/test.sh").read_text()
    assert "pytest -q -rs" in text
    assert text.index("test: running pytest") < text.index("exec .venv/bin/python -m pytest")
    assert "setup-venv.sh test,sb3,human,ray,docs,tutorial,peer " in text
