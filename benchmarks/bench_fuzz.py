"""Robustness figures: the fuzzers' executions and coverage, the soak's packets, the state
machine's examples (docs/robustness.md).

  - fuzz: per harness (dxl, canopen: libFuzzer; status_parser: atheris) the executions, their rate
    and libFuzzer's coverage at the end (cov: edges, ft: features), beside the coverage of the
    seed corpus alone (libFuzzer's INITED line of the same run: what the fuzzing added).  Read
    from the last `make fuzz` logs (build/fuzz/<harness>.log); without them this module runs
    `make fuzz FUZZ_SECONDS=20` first (clang needed).
  - soak: build/fuzz/soak-*.json of the last `python fuzz/soak.py` runs; without the native one,
    a 30-simulated-second native soak runs here.
  - state machine: tests/test_board_state_machine.py run here with its own settings
    (derandomized, as CI): the examples and the commands they sent.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FUZZ_BUILD = ROOT / "build" / "fuzz"
HARNESSES = ("dxl", "canopen", "status_parser")
SHORT_FUZZ_S = 20

_STAT = re.compile(r"^stat::(\w+):\s+(\d+)", re.M)
_COV = re.compile(r"^#(\d+)\s+(INITED|DONE|NEW|REDUCE|pulse)\s+cov: (\d+) ft: (\d+)", re.M)


def parse_fuzz_log(text: str) -> dict[str, int]:
    """libFuzzer's final stats and its coverage at the start (seeds) and at the end."""
    stats = {k: int(v) for k, v in _STAT.findall(text)}
    covs = _COV.findall(text)
    if not covs or "number_of_executed_units" not in stats:
        raise ValueError("not a finished libFuzzer log")
    inited = next((c for c in covs if c[1] == "INITED"), covs[0])
    return {"execs": stats["number_of_executed_units"],
            "execs_per_s": stats["average_exec_per_sec"],
            "seed_cov": int(inited[2]), "seed_ft": int(inited[3]),
            "cov": int(covs[-1][2]), "ft": int(covs[-1][3])}


def fuzz_figures() -> list[tuple[str, float, str]]:
    logs = {h: FUZZ_BUILD / f"{h}.log" for h in HARNESSES}
    if not all(p.exists() for p in logs.values()):
        subprocess.run(["make", "-s", "fuzz", f"FUZZ_SECONDS={SHORT_FUZZ_S}"], cwd=ROOT,
                       check=True)
    out = []
    for h, path in logs.items():
        f = parse_fuzz_log(path.read_text(errors="replace"))
        age_h = (time.time() - path.stat().st_mtime) / 3600
        out += [(f"fuzz_{h}_execs", f["execs"], "runs"),
                (f"fuzz_{h}_execs_per_s", f["execs_per_s"], "runs/s"),
                (f"fuzz_{h}_cov_seeds", f["seed_cov"], "edges"),
                (f"fuzz_{h}_cov", f["cov"], "edges"),
                (f"fuzz_{h}_ft_seeds", f["seed_ft"], "features"),
                (f"fuzz_{h}_ft", f["ft"], "features"),
                (f"fuzz_{h}_log_age", round(age_h, 2), "h")]
    return out


def soak_figures() -> list[tuple[str, float, str]]:
    native = FUZZ_BUILD / "soak-native.json"
    if not native.exists():
        subprocess.run([sys.executable, str(ROOT / "fuzz" / "soak.py"), "--seconds", "30",
                        "--sample", "5"], cwd=ROOT, check=True)
    out = []
    for path in sorted(FUZZ_BUILD.glob("soak-*.json")):
        r = json.loads(path.read_text())
        name = path.stem.removeprefix("soak-").replace("-", "_")
        out += [(f"soak_{name}_simulated", r["simulated_s"], "s"),
                (f"soak_{name}_wall", r["wall_s"], "s"),
                (f"soak_{name}_packets", r["packets"], "packets"),
                (f"soak_{name}_invalid", r["invalid_requests"], "packets"),
                (f"soak_{name}_noise_bytes", r["noise_bytes"], "bytes"),
                (f"soak_{name}_rss_growth", r["rss_growth_kB"], "kB"),
                (f"soak_{name}_py_heap_growth", r["py_growth_B"], "B")]
        if r.get("stack"):
            out += [(f"soak_{name}_stack_unused", r["stack"]["stack_unused_B"], "B"),
                    (f"soak_{name}_link_stack_max", r["stack"]["link_stack_max_B"], "B"),
                    (f"soak_{name}_tick_stack_max", r["stack"]["tick_stack_max_B"], "B")]
    return out


def state_machine_figures() -> list[tuple[str, float, str]]:
    sys.path.insert(0, str(ROOT / "tests"))
    os.environ.setdefault("HYPOTHESIS_PROFILE", "ci")
    import conftest  # noqa: F401  (registers and loads the profile)
    import test_board_state_machine as sm

    t0 = time.perf_counter()
    suite = unittest.defaultTestLoader.loadTestsFromTestCase(sm.BoardMachine.TestCase)
    result = unittest.TextTestRunner(stream=open(os.devnull, "w")).run(suite)
    wall = time.perf_counter() - t0
    if not result.wasSuccessful():
        raise RuntimeError("the board state machine failed: run tests/test_board_state_machine.py")
    return [("state_machine_examples", sm.EXAMPLES["run"], "examples"),
            ("state_machine_commands", sm.EXAMPLES["steps"], "packets"),
            ("state_machine_wall", round(wall, 1), "s")]


def run() -> list[tuple[str, float, str]]:
    return fuzz_figures() + soak_figures() + state_machine_figures()


if __name__ == "__main__":
    for name, value, unit in run():
        print(f"{name}: {value} {unit}")
