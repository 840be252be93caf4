"""Run every benchmarks/bench_*.py and print one `name: value unit` line per figure.

Each module exposes `run() -> list[tuple[str, float, str]]`. Figures are measurements, not
pass/fail: compare them from run to run (timings on a shared 2-core machine are noisy; each module
measures its baseline in the same run and reports the ratio).

First, `# ` lines name the machine, so that a table can be quoted with it: the CPU (lscpu, else
/proc/cpuinfo), its cores, the load average at the start, the BLAS numpy calls and the kernel it
picked at run time (an OpenBLAS built with DYNAMIC_ARCH chooses its kernel for the CPU when it
loads: numpy's show_config names the build, not that choice; the library numpy mapped, found in
/proc/self/maps, answers openblas_get_corename), Python, numpy and the date.
"""

from __future__ import annotations

import ctypes
import datetime
import importlib.util
import os
import platform
import subprocess
import sys
from pathlib import Path

# Every figure is one thread's: OpenBLAS' worker threads spin for a while after each numpy call and
# would take the second core from the timed thread (and from the processes a run measures).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

HERE = Path(__file__).resolve().parent


def _load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (a dataclass looks its module up while it is made)
    spec.loader.exec_module(module)
    return module


def _fields(text: str) -> dict[str, str]:
    """`key: value` lines (lscpu, /proc/cpuinfo) as a dict."""
    rows = (line.split(":", 1) for line in text.splitlines() if ":" in line)
    return {k.strip(): v.strip() for k, v in rows}


def cpu_description() -> str:
    try:
        info = _fields(subprocess.run(["lscpu"], capture_output=True, text=True, check=True,
                                      env={**os.environ, "LC_ALL": "C"}).stdout)
    except (OSError, subprocess.CalledProcessError):
        info = {}
    if "Model name" not in info:  # no lscpu: the first processor of /proc/cpuinfo
        try:
            with open("/proc/cpuinfo") as f:
                rows = _fields(f.read().split("\n\n", 1)[0])
        except OSError:
            rows = {}
        info = {"Model name": rows.get("model name", platform.processor() or "unknown"),
                "CPU family": rows.get("cpu family", "?"), "Model": rows.get("model", "?"),
                "Stepping": rows.get("stepping", "?")}
    text = (f"{info['Model name']} (family {info.get('CPU family', '?')}, model "
            f"{info.get('Model', '?')}, stepping {info.get('Stepping', '?')})")
    if "CPU max MHz" in info:
        text += f", max {float(info['CPU max MHz']):.0f} MHz"
    if "Hypervisor vendor" in info:
        text += f", {info['Hypervisor vendor']} guest"
    return text


def cores_description() -> str:
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{os.cpu_count()} logical CPUs, {usable} usable by this process"


def blas_description() -> str:
    """The BLAS numpy was built with and, for OpenBLAS, the kernel and threads it runs with."""
    import numpy as np

    try:
        build = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        name, version = build.get("name", "?"), build.get("version", "?")
    except (TypeError, KeyError):  # numpy < 1.26: no dicts mode
        name, version = "?", "?"
    np.dot(np.ones((2, 2)), np.ones((2, 2)))  # BLAS loaded and initialised
    numpy_dirs = tuple(str(Path(np.__file__).parent) + suffix for suffix in ("/", ".libs/"))
    with open("/proc/self/maps") as f:
        libs = sorted({line.split()[-1] for line in f
                       if "openblas" in line.rsplit("/", 1)[-1].lower()
                       and line.split()[-1].startswith(numpy_dirs)})
    for path in libs:
        lib = ctypes.CDLL(path)  # already mapped: the handle numpy's calls go through
        for prefix in ("scipy_openblas_", "openblas_"):
            for suffix in ("64_", ""):
                corename = getattr(lib, f"{prefix}get_corename{suffix}", None)
                if corename is None:
                    continue
                corename.restype = ctypes.c_char_p
                threads = getattr(lib, f"{prefix}get_num_threads{suffix}")
                return (f"{name} {version}, kernel {corename().decode()}, {threads()} thread(s)"
                        f" ({Path(path).name})")
    return f"{name} {version} (not an OpenBLAS numpy mapped: no kernel to ask)"


def machine_lines() -> list[str]:
    import numpy as np

    with open("/proc/loadavg") as f:
        load = " ".join(f.read().split()[:3])
    now = datetime.datetime.now().astimezone()
    return [f"machine: {cpu_description()}",
            f"cores: {cores_description()}; load average at start {load} (1, 5, 15 min)",
            f"blas: {blas_description()}",
            f"python: {platform.python_implementation()} {platform.python_version()}, "
            f"numpy {np.__version__}, {platform.system()} {platform.release()}",
            f"date: {now.isoformat(timespec='seconds')}"]


def _format(value: float) -> str:
    if isinstance(value, int) or float(value).is_integer():
        return str(int(value))
    return f"{value:.4g}" if abs(value) < 1000 else f"{value:.0f}"


def main(argv: list[str]) -> int:
    only = set(argv)
    for line in machine_lines():
        print(f"# {line}", flush=True)
    for path in sorted(HERE.glob("bench_*.py")):
        if only and path.stem not in only and path.stem.removeprefix("bench_") not in only:
            continue
        for name, value, unit in _load(path).run():
            print(f"{name}: {_format(value)} {unit}".rstrip(), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
