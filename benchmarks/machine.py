"""What the benchmarks share: the machine's name in their reports, and where the speed reference
(the minimal numba loop, kept outside the project) lies by default."""
import platform
from pathlib import Path

# The team's copy beside the repository (``--reference PATH`` names another).
DEFAULT_REFERENCE = Path(__file__).resolve().parents[1] / ".." / "shared" / "bench" / "minimal_loop.py"


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"
