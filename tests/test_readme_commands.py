"""Every command of the README and of the docs works as a reader types it after the two set-up
commands and ``source .venv/bin/activate``, in a fresh shell, checked without running the long ones.

The commands are read from the documents themselves: the README's shell blocks and its inline
commands (the table of commands, the prose), and the shell blocks of docs/*.md. For each:

- ``handreach SUB ...``: SUB's ``--help`` runs from a fresh ``bash -lc`` with the venv activated,
  and the arguments parse with ``handreach.cli.build_parser()`` (a synopsis such as
  ``--only fig3,fig6,...`` or ``[--seed S]``: every flag it names exists);
- ``python X.py ...``: the file exists, its ``--help`` runs from the fresh shell, and it lists
  every flag the command uses;
- ``pip install ...'.[EXTRAS]'`` and ``scripts/setup-venv.sh EXTRAS``: every extra is in pyproject.toml;
- every executable (handreach, python, pip, jupyter, mkdocs) is the venv's after activation;
- a repository file named (a config, a script, the notebook) exists, and in the quick starts
  (the README, docs/index.md) a run folder a command reads was written by a command before it.

One cheap command runs for real, end to end: train 200 trials, evaluate 20 reaches.

The venv is the repository's ``.venv`` (what the README activates; scripts/test.sh runs the tests
from it), or where there is none the venv running the tests. The fresh shell inherits PYTHONPATH:
a developer testing a source tree through it tests that tree's commands.
"""
import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from handreach.cli import COMMANDS, build_parser

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
QUICK_STARTS = {"README.md", "docs/index.md"}
RUNNERS = {"handreach", "python", "python3", ".venv/bin/python", "pip", "bash", "jupyter", "mkdocs", "source"}
SHELL_LANGUAGES = {"", "bash", "sh", "shell", "console"}
OUTPUT_FLAGS = {"--out", "--output-dir", "--json", "--tensorboard", "--site-dir"}
REPO_FILE = re.compile(r"^(configs|experiments|examples|benchmarks|scripts|docs|src|tests)/|\.(toml|py|ipynb|sh|csv)$")
# A usage line rather than a command: optional parts, alternatives, an ellipsis.
SYNOPSIS = re.compile(r"\[-|\s\[[A-Z]|\||\.\.\.")
# The most one fresh shell may take for a --help: imports only, about a second, more under load.
HELP_TIMEOUT_S = 120


class Command:
    def __init__(self, doc: str, raw: str):
        self.doc, self.raw = doc, " ".join(raw.split())
        text = self.raw.replace("\\|", "|")
        # A usage line, a subcommand named in the prose ("`handreach report` remakes it") or a
        # command with a placeholder (RUN, S): checked for the names it uses, not parsed.
        self.synopsis = (bool(SYNOPSIS.search(self.raw)) or re.fullmatch(r"handreach [a-z-]+", self.raw) is not None
                         or any(re.fullmatch(r"[A-Z][A-Z0-9_]*", w) for w in text.split()))
        self.words = re.findall(r"--[a-z][\w-]*", text) if self.synopsis else shlex.split(text, comments=True)
        self.argv = text.split() if self.synopsis else self.words

    def __repr__(self):
        return f"{self.doc}: {self.raw}"


def _fenced(text: str):
    """(language, body) of each fenced block."""
    return re.findall(r"^```(\w*)\n(.*?)^```\s*$", text, flags=re.M | re.S)


def _block_commands(doc: str, body: str):
    """The commands of a shell block: a line that starts with a runner, the indented lines after
    it (a synopsis' continuation) joined to it, each part of an ``&&`` chain on its own."""
    lines = []
    for line in body.splitlines():
        if line[:1].isspace() and lines:
            lines[-1] += " " + line.strip()
        elif line.split(" ", 1)[0] in RUNNERS:
            lines.append(line)
    for line in lines:
        for part in re.split(r"\s&&\s", line):
            yield Command(doc, part)


def _commands() -> list:
    found = []
    for path in [README, *sorted((ROOT / "docs").glob("*.md"))]:
        doc = str(path.relative_to(ROOT))
        text = path.read_text(encoding="utf-8")
        for language, body in _fenced(text):
            if language in SHELL_LANGUAGES:
                found.extend(_block_commands(doc, body))
        if path == README:
            prose = re.sub(r"^```.*?^```\s*$", "", text, flags=re.M | re.S)
            for span in re.findall(r"`([^`]+)`", prose):
                first = span.split(None, 1)[0]
                if (first in RUNNERS or first.startswith("scripts/")) and len(span.split()) > 1:
                    found.extend(Command(doc, part) for part in re.split(r"\s&&\s", span))
    return found


COMMANDS_FOUND = _commands()


def _handreach_argv(c: Command):
    """The handreach arguments of a command, or None if it runs no handreach command."""
    argv = c.argv
    if argv[:3] == ["python", "-m", "handreach"]:
        return argv[3:]
    if argv[0] == "handreach":
        return argv[1:]
    script = argv[1] if argv[0] == "bash" and len(argv) > 1 else argv[0]
    if script == "scripts/reproduce.sh":   # its arguments go to handreach reproduce
        return ["reproduce", *argv[argv.index(script) + 1:]]
    return None


def _python_script(c: Command):
    if c.argv[0] in ("python", "python3", ".venv/bin/python") and len(c.argv) > 1 and c.argv[1].endswith(".py"):
        return c.argv[1]
    return None


def _venv() -> Path:
    if (ROOT / ".venv" / "bin" / "activate").is_file():
        return ROOT / ".venv"
    if sys.prefix != sys.base_prefix and (Path(sys.prefix) / "bin" / "activate").is_file():
        return Path(sys.prefix)
    pytest.skip("no .venv in the repository and the tests do not run in a venv: nothing to activate")


def fresh_shell(script: str, cwd=ROOT, timeout=HELP_TIMEOUT_S) -> subprocess.CompletedProcess:
    """``script`` in a new login shell that has activated the venv, as a reader's terminal: the
    venv's bin is taken off PATH first, so that only the activation can put it there."""
    venv = _venv()
    env = {k: v for k, v in os.environ.items() if k != "VIRTUAL_ENV"}
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep)
                                  if Path(p).resolve() != (venv / "bin").resolve())
    activate = shlex.quote(str(venv / "bin" / "activate"))
    return subprocess.run(["bash", "-lc", f"source {activate} && {script}"], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout, stdin=subprocess.DEVNULL)


# ---- what the documents say ------------------------------------------------------------------

def test_the_commands_are_found_in_the_documents():
    """The extraction sees the commands a reader types (a check that the checks below check something)."""
    raws = {" ".join(c.argv) for c in COMMANDS_FOUND}
    for expected in ("bash scripts/reproduce.sh", "bash scripts/test.sh", "source .venv/bin/activate",
                     "handreach figures runs/reproduce --only fig3 --out docs/images",
                     "handreach evaluate runs/demo --n 200", "python benchmarks/learning_step.py"):
        assert expected in raws, expected
    assert any(c.raw.startswith("jupyter nbconvert") for c in COMMANDS_FOUND)
    assert sum(c.synopsis for c in COMMANDS_FOUND if c.doc == "README.md") >= 10   # the table of commands


def test_the_readme_activates_the_venv_before_its_first_command():
    text = README.read_text(encoding="utf-8")
    activate = text.index("source .venv/bin/activate")
    # the first command that needs it: in a code span or at the start of a line of a shell block
    in_blocks = [m.start(1) + n.start() for m in re.finditer(r"^```\w*\n(.*?)^```", text, flags=re.M | re.S)
                 for n in re.finditer(r"^(handreach|python|jupyter) ", m.group(1), flags=re.M)]
    first = min(in_blocks + [m.start() for m in re.finditer(r"`(handreach|python|jupyter) ", text)])
    assert text.index("bash scripts/test.sh") < activate < first


def test_the_set_up_scripts_end_by_printing_the_activation_line():
    for script in ("scripts/reproduce.sh", "scripts/setup-venv.sh"):
        lines = [line.strip() for line in (ROOT / script).read_text().splitlines() if line.strip()]
        last_echo = [line for line in lines if line.startswith("echo")][-1]
        assert last_echo == 'echo "source .venv/bin/activate"', script
    # reproduce.sh prints it after handreach reproduce, so it does not exec into it
    text = (ROOT / "scripts/reproduce.sh").read_text()
    assert "exec " not in text and text.index("handreach reproduce") < text.index('echo "source .venv/bin/activate"')


# ---- each command, checked without running it ------------------------------------------------

def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return parser, action.choices


@pytest.mark.parametrize("c", [c for c in COMMANDS_FOUND if _handreach_argv(c) is not None], ids=repr)
def test_handreach_commands_parse(c):
    argv = _handreach_argv(c)
    parser, subparsers = _subparsers()
    if not argv or argv[0].startswith("-"):   # handreach --version
        assert argv in ([], ["--version"]), c
        return
    assert argv[0] in COMMANDS, f"{c}: no such subcommand"
    if c.synopsis:
        known = {flag for action in subparsers[argv[0]]._actions for flag in action.option_strings}
        missing = [flag for flag in c.words if flag not in known]
        assert not missing, f"{c}: handreach {argv[0]} has no {missing}"
        return
    said = io.StringIO()
    try:
        with contextlib.redirect_stderr(said):
            parser.parse_args(argv)
    except SystemExit:
        pytest.fail(f"{c}: does not parse: {said.getvalue().strip().splitlines()[-1]}")


def _extras_of(c: Command):
    if c.argv[:2] == ["bash", "scripts/setup-venv.sh"] and len(c.argv) > 2 and not c.synopsis:
        return c.argv[2].split(",")
    spec = next((w for w in c.words if re.fullmatch(r"(\.|handreach)\[[\w,]+\]", w)), None) if "pip" in c.words else None
    return spec[spec.index("[") + 1:-1].split(",") if spec else None


def test_the_extras_named_exist():
    extras = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
    named = [(c, _extras_of(c)) for c in COMMANDS_FOUND if _extras_of(c)]
    assert any(c.doc == "README.md" for c, _ in named)
    for c, wanted in named:
        assert set(wanted) <= extras, f"{c}: no extra {set(wanted) - extras} in pyproject.toml"
    # what the README says the test script installs is what it installs
    said = re.search(r"The test script installs the `([\w,]+)`", README.read_text(encoding="utf-8")).group(1)
    assert f"setup-venv.sh {said} " in (ROOT / "scripts/test.sh").read_text() and set(said.split(",")) <= extras


def _run_folders_read(c: Command, argv):
    """The folders a handreach command reads as its RUN."""
    if argv and argv[0] in ("evaluate", "figures", "report", "compare", "compare-runs") and not c.synopsis:
        positionals, skip = [], False
        for word in argv[1:]:
            if skip:
                skip = False
            elif word.startswith("--"):
                skip = "=" not in word and word not in ("--pdf", "--quiet", "--log-x", "--no-fig3", "--no-figures")
            else:
                positionals.append(word.split("=", 1)[-1])
        return positionals
    return []


def test_the_files_named_exist_and_the_folders_read_were_written():
    outputs = {}
    for c in COMMANDS_FOUND:
        outputs.setdefault(c.doc, {"runs/reproduce"})   # handreach reproduce's default --out
        if c.synopsis:
            continue
        words = c.words
        for i, word in enumerate(words):
            if i and words[i - 1] in OUTPUT_FLAGS:
                outputs[c.doc].add(word.rstrip("/"))
            elif REPO_FILE.search(word) and not re.search(r"[A-Z]{3}", word) and not word.startswith("-"):
                assert (ROOT / word).exists(), f"{c}: {word} does not exist"
        if c.doc in QUICK_STARTS:
            for folder in _run_folders_read(c, _handreach_argv(c) or []):
                assert folder.rstrip("/") in outputs[c.doc], f"{c}: nothing before it writes {folder}"


def test_the_notebook_command_writes_outside_the_source_tree():
    c = next(c for c in COMMANDS_FOUND if c.doc == "README.md" and c.raw.startswith("jupyter nbconvert"))
    words = c.words
    out = words[words.index("--output-dir") + 1]
    assert out.rstrip("/") + "/" in (ROOT / ".gitignore").read_text().split()   # git-ignored: runs/
    # Read from stdin, the kernel runs in the current folder; given a path, nbconvert runs it in the
    # notebook's folder, and the notebook's runs/tutorial would land in examples/.
    assert "--stdin" in words and words[words.index("<") + 1] == "examples/tutorial.ipynb"


# ---- in a fresh shell with the venv activated ------------------------------------------------

def test_every_executable_is_the_venv_s_after_activation():
    venv = _venv()
    wanted = sorted({c.argv[0] for c in COMMANDS_FOUND} & {"handreach", "python", "pip", "jupyter", "mkdocs"})
    assert {"handreach", "python", "jupyter"} <= set(wanted)
    result = fresh_shell("command -v " + " ".join(wanted))
    assert result.returncode == 0, result.stdout + result.stderr
    where = result.stdout.split()[-len(wanted):]   # after anything a login script prints
    assert len(where) == len(wanted), (wanted, where)
    for name, path in zip(wanted, where):
        assert Path(path).parent.resolve() == (venv / "bin").resolve(), (name, path)


def test_handreach_help_runs_for_every_subcommand_used():
    subs = sorted({argv[0] for c in COMMANDS_FOUND if (argv := _handreach_argv(c)) and not argv[0].startswith("-")})
    script = "; ".join(f"handreach {s} --help >/dev/null || echo FAILED {s}" for s in subs)
    result = fresh_shell(f"{script}; handreach --version; python -m handreach --version", timeout=60 * len(subs))
    assert result.returncode == 0 and "FAILED" not in result.stdout, result.stdout + result.stderr
    import handreach
    assert result.stdout.split("\n")[-3:] == [f"handreach {handreach.__version__}"] * 2 + [""]


@pytest.mark.parametrize("script", sorted({s for c in COMMANDS_FOUND if (s := _python_script(c))}))
def test_python_scripts_exist_and_take_the_flags_used(script):
    assert (ROOT / script).is_file(), script
    result = fresh_shell(f"python {shlex.quote(script)} --help")
    assert result.returncode == 0, result.stdout + result.stderr
    for c in COMMANDS_FOUND:
        if _python_script(c) == script:
            used = set(re.findall(r"--[a-z][\w-]*", c.raw))
            missing = [flag for flag in used if flag not in result.stdout]
            assert not missing, f"{c}: {script} --help lists no {missing}"


def test_jupyter_nbconvert_is_there():
    """`jupyter nbconvert` comes with nbconvert, in the tutorial extra (scripts/test.sh installs it)."""
    probe = fresh_shell("python -c 'import nbconvert'")
    if probe.returncode != 0:
        if os.environ.get("CI") == "true":
            pytest.fail("nbconvert is missing in CI: scripts/test.sh installs the tutorial extra")
        pytest.skip("nbconvert is not installed in the venv (pip install -e '.[tutorial]')")
    result = fresh_shell("jupyter nbconvert --version")
    assert result.returncode == 0 and re.fullmatch(r"\d+\.\d+.*\n", result.stdout), result.stdout + result.stderr


def test_train_and_evaluate_end_to_end_from_a_fresh_shell(tmp_path):
    run = tmp_path / "r"
    result = fresh_shell(f"handreach train --out {shlex.quote(str(run))} --trials 200 --quiet && "
                         f"handreach evaluate {shlex.quote(str(run))} --n 20 --quiet", timeout=600)
    assert result.returncode == 0, result.stdout + result.stderr
    assert (run / "evaluation.json").is_file() and (run / "evaluation.reaches.csv").is_file()
    assert result.stdout.startswith("trained the paper learner: 200 trials")
    assert "20 reaches at dt 0.01 s" in result.stdout
    assert "human-like (the movement rule: straight, bell-shaped from onset to offset) " in result.stdout
