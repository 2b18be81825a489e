"""What the package metadata promises a user before they install: the systems it runs on and an
extra for the tutorial."""
import json
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]


def test_the_metadata_names_the_systems_the_run_folder_lock_works_on():
    # the lock of a run folder (handreach.runtime.files) is fcntl.flock: POSIX systems, not Windows
    assert "import fcntl" in (ROOT / "src" / "handreach" / "runtime" / "files.py").read_text(encoding="utf-8")
    systems = [c for c in PROJECT["classifiers"] if c.startswith("Operating System ::")]
    assert systems == ["Operating System :: POSIX :: Linux", "Operating System :: MacOS"]


def _name(requirement: str) -> str:
    return re.match(r"[A-Za-z0-9_.-]+(\[[^]]*\])?", requirement).group(0).lower()


def test_the_tutorial_extra_installs_what_the_notebook_and_nbconvert_need():
    extras = PROJECT["optional-dependencies"]
    tutorial = {_name(r) for r in extras["tutorial"]}
    assert {"nbconvert", "ipykernel", "pandas", "handreach[sb3]"} <= tutorial
    # every third-party module the notebook imports comes with the package or this extra
    notebook = json.loads((ROOT / "examples" / "tutorial.ipynb").read_text(encoding="utf-8"))
    code = "\n".join("".join(c["source"]) for c in notebook["cells"] if c["cell_type"] == "code")
    imported = set(re.findall(r"^\s*(?:import|from)\s+(\w+)", code, flags=re.M))
    provided = {"handreach", "pathlib", "shutil", "json", "numpy", "matplotlib", "gymnasium",   # stdlib, the core
                "torch", "stable_baselines3"}                                               # the sb3 extra
    assert imported <= provided, imported - provided
    sb3 = {_name(r) for r in extras["sb3"]}
    assert {"stable-baselines3", "torch"} <= sb3
    assert "to_pandas" in code   # hence pandas
