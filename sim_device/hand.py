"""The virtual hand: a person's hand holding the arm's end effector, scripted (csrc/arm.h).

    hand = load_hand("seed000")                # a built-in (sim_device/hands/) or a TOML file
    board.attach_hand(hand)                    # takes hold start_s later, where the arm is then
    board.step(40.0)
    log = board.hand_log()                     # HandLog: t, target, end effector, force

The hand reaches for the arm and takes hold `start_s` after it is attached (until then it
exerts nothing), where the end effector is then; from there a spring-damper pulls the end
effector towards the hand's own target, which moves through the points, each along a
minimum-jerk profile (Flash & Hogan 1985) of `move_s` and a rest of `rest_s`:

    F = stiffness (x_hand - x_ee) + damping (xdot_hand - xdot_ee)      on the arm; -F on the hand

A hand file (TOML):

    [hand]
    stiffness_n_m = 500.0        # k_h, N/m
    damping_n_s_m = 60.0         # b_h, N s/m
    start_s = 1.0                # when it takes hold (after it is attached)
    move_s = 4.0                 # defaults of every point
    rest_s = 2.0
    source = "..."               # optional, free text

    [[point]]                    # in order; move_s / rest_s per point override the defaults
    xyz = [0.5, 1.5, 0.25]
    move_s = 5.0
"""

from __future__ import annotations

import ctypes
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

HANDS_DIR = Path(__file__).resolve().parent / "hands"
HAND_MAX_POINTS = 64  # ARM_HAND_MAX_POINTS
LOG_COLUMNS = 10  # ARM_HAND_LOG_COLUMNS: t, x_h (3), x_e (3), F (3)
_HAND_KEYS = {"stiffness_n_m", "damping_n_s_m", "start_s", "move_s", "rest_s", "source"}
_POINT_KEYS = {"xyz", "move_s", "rest_s"}


class HandError(ValueError):
    """A hand file or hand is not usable (the file and the field named)."""


_P64 = ctypes.c_double * HAND_MAX_POINTS


class HandParams(ctypes.Structure):
    """arm_hand_params_t."""

    _fields_ = [
        ("n_points", ctypes.c_uint32),
        ("xyz_m", (ctypes.c_double * 3) * HAND_MAX_POINTS),
        ("move_s", _P64),
        ("rest_s", _P64),
        ("start_s", ctypes.c_double),
        ("stiffness_N_m", ctypes.c_double),
        ("damping_N_s_m", ctypes.c_double),
    ]


@dataclass(frozen=True)
class VirtualHand:
    """The scripted hand: points (m, base frame) with the move to each and the rest at each (s)."""

    points_m: tuple[tuple[float, float, float], ...]
    move_s: tuple[float, ...]
    rest_s: tuple[float, ...]
    start_s: float = 1.0
    stiffness_n_m: float = 500.0
    damping_n_s_m: float = 60.0
    name: str = ""
    source: str = ""

    def __post_init__(self):
        n = len(self.points_m)
        if not 1 <= n <= HAND_MAX_POINTS:
            raise HandError(f"a hand needs 1..{HAND_MAX_POINTS} points, got {n}")
        if len(self.move_s) != n or len(self.rest_s) != n:
            raise HandError("one move_s and one rest_s per point")
        for name, value, ok in (("stiffness_n_m", self.stiffness_n_m, lambda v: v > 0),
                                ("damping_n_s_m", self.damping_n_s_m, lambda v: v >= 0),
                                ("start_s", self.start_s, lambda v: v >= 0)):
            if not (math.isfinite(value) and ok(value)):
                raise HandError(f"{name} = {value!r} is not usable")
        for k, (p, mv, rs) in enumerate(zip(self.points_m, self.move_s, self.rest_s,
                                            strict=True), start=1):
            if len(p) != 3 or not all(math.isfinite(v) for v in p):
                raise HandError(f"point {k}: xyz must be 3 finite numbers, not {p!r}")
            if not (math.isfinite(mv) and mv > 0 and math.isfinite(rs) and rs >= 0):
                raise HandError(f"point {k}: move_s must be > 0 and rest_s >= 0 "
                                f"(got {mv!r}, {rs!r})")

    @property
    def duration_s(self) -> float:
        """From being attached to the end of the last rest."""
        return self.start_s + float(sum(self.move_s) + sum(self.rest_s))

    def arrival_s(self) -> np.ndarray:
        """Hand time at which the target reaches each point."""
        ends = np.cumsum(np.add(self.move_s, self.rest_s)) - np.asarray(self.rest_s)
        return self.start_s + ends

    def params(self) -> HandParams:
        p = HandParams(n_points=len(self.points_m), start_s=self.start_s,
                       stiffness_N_m=self.stiffness_n_m, damping_N_s_m=self.damping_n_s_m)
        for k, (xyz, mv, rs) in enumerate(zip(self.points_m, self.move_s, self.rest_s,
                                              strict=True)):
            p.xyz_m[k][:] = [float(v) for v in xyz]
            p.move_s[k], p.rest_s[k] = mv, rs
        return p


@dataclass(frozen=True)
class HandLog:
    """What the hand logged at each evaluation of the arm terms from the moment it took hold:
    hand time t (K,; since it was attached), its target, the end effector and the force on the
    arm (K, 3 each)."""

    t_s: np.ndarray
    target_m: np.ndarray
    ee_m: np.ndarray
    force_n: np.ndarray

    @classmethod
    def of_rows(cls, rows: np.ndarray) -> HandLog:
        return cls(rows[:, 0].copy(), rows[:, 1:4].copy(), rows[:, 4:7].copy(),
                   rows[:, 7:10].copy())

    @property
    def reaction_force_n(self) -> np.ndarray:
        """|F|: the force the hand feels (K,)."""
        return np.linalg.norm(self.force_n, axis=-1)

    @property
    def position_error_m(self) -> np.ndarray:
        """|x_hand - x_ee| (K,)."""
        return np.linalg.norm(self.target_m - self.ee_m, axis=-1)


class HandRecorder:
    """The log buffer a board or plant's hand writes into (caller-owned memory, csrc/arm.h)."""

    def __init__(self, hand: VirtualHand, step_s: float, update_steps: int):
        rows = math.ceil(hand.duration_s / (step_s * update_steps)) + 16
        self.hand = hand
        self.params = hand.params()
        self.buffer = np.zeros((rows, LOG_COLUMNS))

    @property
    def pointer(self):
        return self.buffer.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    @property
    def capacity(self) -> int:
        return self.buffer.shape[0]

    def log(self, rows: int) -> HandLog:
        return HandLog.of_rows(self.buffer[:rows])


def builtin_hands() -> dict[str, Path]:
    return {p.stem: p for p in sorted(HANDS_DIR.glob("*.toml"))}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise HandError(f"{where} = {value!r} is not a finite number")
    return float(value)


def parse_hand(text: str, source: str = "<hand>") -> VirtualHand:
    """A hand from the TOML text of a hand file (module docstring)."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise HandError(f"{source}: {exc}") from None
    unknown = set(doc) - {"hand", "point"}
    if unknown:
        raise HandError(f"{source}: unknown table(s) {', '.join(sorted(unknown))}")
    table = doc.get("hand", {})
    if not isinstance(table, dict) or set(table) - _HAND_KEYS:
        raise HandError(f"{source} [hand]: unknown key(s) "
                        f"{', '.join(sorted(set(table) - _HAND_KEYS))}")
    defaults = {k: _number(table[k], f"{source} [hand] {k}") for k in _HAND_KEYS - {"source"}
                if k in table}
    points = doc.get("point")
    if not isinstance(points, list) or not points:
        raise HandError(f"{source}: no [[point]] tables")
    xyz, move, rest = [], [], []
    for k, p in enumerate(points, start=1):
        where = f"{source} point {k}"
        if not isinstance(p, dict) or set(p) - _POINT_KEYS:
            raise HandError(f"{where}: unknown key(s) {', '.join(sorted(set(p) - _POINT_KEYS))}")
        v = p.get("xyz")
        if not isinstance(v, list) or len(v) != 3:
            raise HandError(f"{where}: xyz must be a list of 3 numbers, not {v!r}")
        xyz.append(tuple(_number(c, f"{where} xyz") for c in v))
        for key, out in (("move_s", move), ("rest_s", rest)):
            if key in p:
                out.append(_number(p[key], f"{where} {key}"))
            elif key in defaults:
                out.append(defaults[key])
            else:
                raise HandError(f"{where}: no {key} (and no default in [hand])")
    kwargs = {k: defaults[k] for k in ("stiffness_n_m", "damping_n_s_m", "start_s")
              if k in defaults}
    try:
        return VirtualHand(tuple(xyz), tuple(move), tuple(rest), name=Path(source).stem,
                           source=str(table.get("source", "")), **kwargs)
    except HandError as exc:
        raise HandError(f"{source}: {exc}") from None


def load_hand(hand: str | Path) -> VirtualHand:
    """A built-in hand by name (sim_device/hands/: seed000) or a hand file."""
    path = Path(hand)
    if not path.is_file():
        builtins = builtin_hands()
        if str(hand) not in builtins:
            raise HandError(f"no hand {str(hand)!r}: not a file, nor a built-in "
                            f"({', '.join(builtins)})")
        path = builtins[str(hand)]
    try:
        text = path.read_text()
    except OSError as exc:
        raise HandError(f"cannot read hand file {path}: {exc.strerror}") from None
    return parse_hand(text, str(path))
