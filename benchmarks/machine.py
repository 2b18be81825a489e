"""What the benchmarks share: the machine's name in their reports, where the speed reference
(the minimal numba loop, kept outside the project) lies by default, and a child process timed."""
import platform
import resource
import subprocess
import sys
import time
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


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(cmd, env, cwd=None) -> tuple[float, float, str]:
    """(CPU s, wall s, stdout) of one child process; its CPU counts the children it reaped
    (a pool's workers). A failure ends the benchmark with the child's last stderr."""
    cpu0, t0 = _children_cpu(), time.perf_counter()
    proc = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    if proc.returncode != 0:
        sys.exit(f"{' '.join(map(str, cmd))} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    return cpu, wall, proc.stdout
