"""Robot descriptions: one TOML file per robot, read by this one parser for every side.

    desc = load_description("seed3dof")     # a built-in name (motor_models/robots/) or a path
    desc.arm                                # its SerialChain (every joint has a dh row) or None
    desc.joints[1].gear_ratio               # each joint's device keys, checked
    load_arm("seed3dof")                    # desc.chain(): the arm, or an error saying why not
    load_robot_model("seed3dof")            # desc.model(): what an emulator needs (drives, arm)

The host's joint units (host/robot.py: Joint, Robot) are a view over the same description, and
the emulator builds its board from desc.model(), so both sides read every key the same way.

    [robot]
    name = "seed3dof"                # default: the file's stem
    convention = "standard"          # "standard" (seed 000 eq. 1-2) or "modified" (Craig)
    gravity_m_s2 = [0.0, 0.0, -9.81] # base frame; default as shown
    tool = { a = 0.0, alpha = 0.0, d = 0.1, theta_offset = 0.0 }   # optional fixed last frame
    source = "..."                   # optional, free text

    [[joint]]                        # one table per joint, in chain order
    name = "shoulder"                # unique
    id = 2                           # ID of the axis driving it (0..252, unique)
    motor = "seed004"                # motor_models preset the emulator drives it with
    gear_ratio = 66.0                # motor revolutions per joint revolution
    counts_per_rev = 2048            # encoder counts per motor revolution (x4 decoding)
    zero_offset_counts = 0           # counts at joint angle 0
    min_rad = -3.14159               # joint limits (optional, both or neither; m if prismatic)
    max_rad = 3.14159
    dh = { a = 1.0, alpha = 0.0, d = 0.0, theta_offset = 0.0 }      # missing entries are 0
    prismatic = false                # optional; then q is added to d
    mass_kg = 5.0                    # optional inertial data of the link the joint moves,
    com_m = [-0.5, 0.0, 0.0]         # centre of mass in frame i,
    inertia_kg_m2 = [[0, 0, 0], [0, 0.4167, 0], [0, 0, 0.4167]]     # about the centre of mass

  counts = zero_offset_counts + rad * gear_ratio * counts_per_rev / (2 pi)

Every key is optional to the parser; each view asks for what it needs (the host's joint units:
name, id, gear_ratio, counts_per_rev; the emulator: motor, gear_ratio, counts_per_rev; the arm: a
dh row on every joint) and names what is missing. In the modified convention a joint's dh row
holds alpha_{i-1}, a_{i-1}, d_i, theta_i (one row of Craig's table) and `tool` the constant last
row. Unknown keys are an error (typos must not pass silently).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from motor_models.dc_motor import Drive, Gearbox
from motor_models.kinematics import CONVENTIONS, STANDARD, Link, SerialChain, _dh_matrices

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"

ROBOT_KEYS = frozenset({"name", "convention", "gravity_m_s2", "tool", "source"})
# the joint's axis and drive train (the host's units, the emulator's drive)
DEVICE_JOINT_KEYS = frozenset(
    {
        "name",
        "id",
        "motor",
        "gear_ratio",
        "counts_per_rev",
        "zero_offset_counts",
        "min_rad",
        "max_rad",
        "model",
    }
)
# the joint's link of the arm (kinematics, inertia)
ARM_JOINT_KEYS = frozenset({"dh", "prismatic", "mass_kg", "com_m", "inertia_kg_m2"})
DH_KEYS = ("a", "alpha", "d", "theta_offset")
MAX_ID = 252  # the largest unicast ID on the wire


class RobotDescriptionError(ValueError):
    """A robot description is missing a field or holds a wrong one (file and field named)."""


def builtin_robots() -> dict[str, Path]:
    """Built-in descriptions by name (the file stem in motor_models/robots/)."""
    return {p.stem: p for p in sorted(ROBOTS_DIR.glob("*.toml"))}


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RobotDescriptionError(f"{where} = {value!r} is not a finite number")
    return float(value)


def _vector(value, n: int, where: str) -> tuple[float, ...]:
    if not isinstance(value, list) or len(value) != n:
        raise RobotDescriptionError(f"{where} must be a list of {n} numbers, not {value!r}")
    return tuple(_number(v, f"{where}[{k}]") for k, v in enumerate(value))


def _dh(table, where: str) -> dict[str, float]:
    if not isinstance(table, dict):
        raise RobotDescriptionError(f"{where} must be a table {{a, alpha, d, theta_offset}}")
    unknown = set(table) - set(DH_KEYS)
    if unknown:
        raise RobotDescriptionError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
    return {k: _number(table.get(k, 0.0), f"{where}.{k}") for k in DH_KEYS}


def _typed(table: dict, key: str, kind: type, where: str):
    """table[key] if it is a kind (bool is not an int here), else the error naming it."""
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, kind):
        raise RobotDescriptionError(f"{where}: {key} = {value!r} has the wrong type")
    return value


def _link(table: dict, where: str, lo: float, hi: float) -> Link:
    """The link a joint moves: its dh row, joint type and inertial data; q limited to [lo, hi]."""
    dh = _dh(table["dh"], f"{where} dh")
    prismatic = table.get("prismatic", False)
    if not isinstance(prismatic, bool):
        raise RobotDescriptionError(f"{where}: prismatic must be true or false")
    mass = _number(table.get("mass_kg", 0.0), f"{where} mass_kg")
    if mass < 0:
        raise RobotDescriptionError(f"{where}: mass_kg must not be negative")
    com = _vector(table.get("com_m", [0.0, 0.0, 0.0]), 3, f"{where} com_m")
    rows = table.get("inertia_kg_m2", [[0.0] * 3] * 3)
    if not isinstance(rows, list) or len(rows) != 3:
        raise RobotDescriptionError(f"{where} inertia_kg_m2 must be a 3x3 list of lists")
    inertia = tuple(_vector(r, 3, f"{where} inertia_kg_m2[{k}]") for k, r in enumerate(rows))
    arr = np.array(inertia)
    if not np.allclose(arr, arr.T, atol=1e-12) or np.linalg.eigvalsh(arr).min() < -1e-12:
        raise RobotDescriptionError(
            f"{where}: inertia_kg_m2 must be symmetric positive semidefinite"
        )
    return Link(
        a=dh["a"],
        alpha=dh["alpha"],
        d=dh["d"],
        theta_offset=dh["theta_offset"],
        prismatic=prismatic,
        name=str(table.get("name", "")),
        min_q=lo,
        max_q=hi,
        mass_kg=mass,
        com_m=com,
        inertia_kg_m2=inertia,
    )


@dataclass(frozen=True)
class JointDescription:
    """One [[joint]] table, every key checked; None where the file leaves a key out. `where`
    names the table in messages ("FILE joint K")."""

    where: str
    name: str = ""
    id: int | None = None
    motor: str | None = None
    gear_ratio: float | None = None
    counts_per_rev: int | None = None
    zero_offset_counts: int = 0
    min_rad: float | None = None
    max_rad: float | None = None
    model: str | None = None  # the Dynamixel model the emulator presents (sim_device.compat)
    link: Link | None = None  # with a dh row: the link of the arm this joint moves

    def require(self, keys, why: str = "") -> None:
        """RobotDescriptionError naming the first of keys the table leaves out."""
        for key in keys:
            if getattr(self, key) in (None, ""):
                raise RobotDescriptionError(f"{self.where}: missing {key}{why}")


def _joint(table, where: str) -> JointDescription:
    if not isinstance(table, dict):
        raise RobotDescriptionError(f"{where}: [[joint]] must be a table")
    unknown = set(table) - DEVICE_JOINT_KEYS - ARM_JOINT_KEYS
    if unknown:
        raise RobotDescriptionError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
    keys = {}
    for key, kind in (("name", str), ("id", int), ("motor", str), ("counts_per_rev", int),
                      ("zero_offset_counts", int), ("model", str)):
        if key in table:
            keys[key] = _typed(table, key, kind, where)
    for key in ("gear_ratio", "min_rad", "max_rad"):
        if key in table:
            keys[key] = _number(table[key], f"{where} {key}")
    if not 0 <= keys.get("id", 0) <= MAX_ID:
        raise RobotDescriptionError(f"{where}: id {keys['id']} outside 0..{MAX_ID}")
    if keys.get("gear_ratio", 1) <= 0 or keys.get("counts_per_rev", 1) <= 0:
        raise RobotDescriptionError(f"{where}: gear_ratio and counts_per_rev must be positive")
    if ("min_rad" in keys) != ("max_rad" in keys):
        raise RobotDescriptionError(f"{where}: give both min_rad and max_rad, or neither")
    lo, hi = keys.get("min_rad", -math.inf), keys.get("max_rad", math.inf)
    if not lo < hi:
        raise RobotDescriptionError(f"{where}: min_rad must be below max_rad")
    arm_keys = set(table) & ARM_JOINT_KEYS
    if arm_keys and "dh" not in table:
        raise RobotDescriptionError(
            f"{where}: missing dh = {{a, alpha, d, theta_offset}} (for {', '.join(arm_keys)})")
    link = _link(table, where, lo, hi) if "dh" in table else None
    return JointDescription(where=where, link=link, **keys)


def _robot_table(doc: dict, source: str) -> dict:
    """The description's [robot] table, its keys checked (an unknown key is an error)."""
    robot = doc.get("robot", {})
    if not isinstance(robot, dict):
        raise RobotDescriptionError(f"{source}: [robot] must be a table")
    unknown = set(robot) - ROBOT_KEYS
    if unknown:
        raise RobotDescriptionError(
            f"{source} [robot]: unknown key(s) {', '.join(sorted(unknown))}"
        )
    for key in ("name", "source"):
        if key in robot:
            _typed(robot, key, str, f"{source} [robot]")
    return robot


def _chain(robot: dict, joints: tuple[JointDescription, ...], name: str,
           source: str) -> SerialChain | None:
    """The arm when every joint has a dh row, None when none has; an error for some."""
    missing = [j for j in joints if j.link is None]
    if len(missing) == len(joints):
        return None
    if missing:
        raise RobotDescriptionError(
            f"{missing[0].where}: missing dh = {{a, alpha, d, theta_offset}} ("
            f"{len(joints) - len(missing)} of {len(joints)} joints have a dh row; give every "
            "joint one, or none)")
    convention = robot.get("convention", STANDARD)
    if convention not in CONVENTIONS:
        raise RobotDescriptionError(
            f"{source}: convention = {convention!r}; use one of {', '.join(CONVENTIONS)}"
        )
    gravity = _vector(robot.get("gravity_m_s2", [0.0, 0.0, -9.81]), 3, f"{source} gravity_m_s2")
    tool = np.eye(4)
    if "tool" in robot:
        t = _dh(robot["tool"], f"{source} tool")
        tool = _dh_matrices(convention, t["a"], t["alpha"], t["theta_offset"], t["d"])
    return SerialChain(links=tuple(j.link for j in joints), convention=convention, tool=tool,
                       gravity_m_s2=gravity, name=name)


@dataclass(frozen=True)
class JointDrive:
    """A joint's drive as a description names it: Dynamixel ID, motor preset + gearbox, and the
    encoder count at joint position 0."""

    name: str
    id: int
    drive: Drive
    zero_offset_counts: int = 0
    model: str | None = None  # the Dynamixel X-series model it presents; None: hilbridge's own

    @property
    def zero_rad(self) -> float:
        """Motor shaft angle at joint position 0."""
        return 2.0 * math.pi * self.zero_offset_counts / self.drive.encoder.counts_per_rev


@dataclass(frozen=True)
class RobotModel:
    """What an emulator needs of a description: the drives, and the arm when it has DH rows."""

    name: str
    joints: tuple[JointDrive, ...]
    arm: SerialChain | None


@dataclass(frozen=True)
class RobotDescription:
    """A parsed description: its joints' keys and, when every joint has a dh row, its arm."""

    name: str
    source: str
    joints: tuple[JointDescription, ...]
    arm: SerialChain | None

    def chain(self) -> SerialChain:
        """The arm; RobotDescriptionError naming the first joint without a dh row if none."""
        if self.arm is None:
            raise RobotDescriptionError(
                f"{self.joints[0].where}: missing dh = {{a, alpha, d, theta_offset}}")
        return self.arm

    def model(self) -> RobotModel:
        """The drives (and arm) an emulator builds its board from; each joint needs motor,
        gear_ratio and counts_per_rev."""
        drives = []
        for j in self.joints:
            j.require(("motor", "gear_ratio", "counts_per_rev"), " (needed to emulate the joint)")
            drive = joint_drive(j.motor, j.gear_ratio, j.counts_per_rev, j.where)
            drives.append(JointDrive(name=j.name, id=j.id or 0, drive=drive,
                                     zero_offset_counts=j.zero_offset_counts, model=j.model))
        return RobotModel(name=self.name, joints=tuple(drives), arm=self.arm)


def parse_description(doc: dict | str, source: str = "<robot>") -> RobotDescription:
    """A description from TOML text or the dict tomllib makes of it; `source` names it in
    messages (and gives the name when [robot] has none)."""
    if isinstance(doc, str):
        try:
            doc = tomllib.loads(doc)
        except tomllib.TOMLDecodeError as exc:
            raise RobotDescriptionError(f"{source}: {exc}") from None
    if not isinstance(doc, dict):
        raise RobotDescriptionError(f"{source}: not a TOML document")
    unknown = set(doc) - {"robot", "joint"}
    if unknown:
        raise RobotDescriptionError(f"{source}: unknown table(s) {', '.join(sorted(unknown))}")
    robot = _robot_table(doc, source)
    name = robot.get("name", Path(source).stem)
    tables = doc.get("joint")
    if not isinstance(tables, list) or not tables:
        raise RobotDescriptionError(f"{source}: no [[joint]] tables")
    joints = tuple(_joint(t, f"{source} joint {k + 1}") for k, t in enumerate(tables))
    for attr in ("id", "name"):
        values = [getattr(j, attr) for j in joints if getattr(j, attr) not in (None, "")]
        if len(set(values)) != len(values):
            raise RobotDescriptionError(f"{source}: joint {attr}s are not unique: {values}")
    return RobotDescription(name=name, source=source, joints=joints,
                            arm=_chain(robot, joints, name, source))


def load_description(robot: str | Path) -> RobotDescription:
    """The description in a TOML file, or a built-in one by name (builtin_robots)."""
    path = Path(robot)
    if not path.is_file():
        builtins = builtin_robots()
        if str(robot) not in builtins:
            raise RobotDescriptionError(
                f"no robot {str(robot)!r}: not a file, nor a built-in ({', '.join(builtins)})"
            )
        path = builtins[str(robot)]
    try:
        text = path.read_text()
    except OSError as exc:
        raise RobotDescriptionError(f"cannot read robot description {path}: {exc}") from None
    return parse_description(text, str(path))


def parse_arm(doc: dict | str, source: str = "<robot>") -> SerialChain:
    """The SerialChain of a description (TOML text or the dict tomllib gives)."""
    return parse_description(doc, source).chain()


def load_arm(robot: str | Path) -> SerialChain:
    """The arm of a built-in robot (`seed3dof`, `faraman-ac2`, `faraman-at2`) or of a TOML file."""
    return load_description(robot).chain()


def load_robot_model(robot: str | Path) -> RobotModel:
    """The drives (and arm, if every joint has a dh row) of a built-in robot or a TOML file."""
    return load_description(robot).model()


def joint_drive(motor: str, gear_ratio: float, counts_per_rev: int, where: str) -> Drive:
    """The drive of a joint that names a motor preset: a bare motor gets the joint's gearhead, a
    preset with its own gearbox must agree with gear_ratio, and the encoder with counts_per_rev."""
    from motor_models.presets import get_drive

    try:
        drive = get_drive(motor)
    except ValueError as exc:
        raise RobotDescriptionError(f"{where}: {exc}") from None
    if drive.encoder.counts_per_rev != counts_per_rev:
        raise RobotDescriptionError(
            f"{where}: counts_per_rev {counts_per_rev} but motor {motor}'s "
            f"encoder gives {drive.encoder.counts_per_rev}"
        )
    if drive.gearbox.ratio == 1.0:  # a bare motor preset: the description adds the gearhead
        return replace(drive, gearbox=Gearbox(ratio=gear_ratio, name=f"{gear_ratio:g}:1"))
    if drive.gearbox.ratio != gear_ratio:
        raise RobotDescriptionError(
            f"{where}: gear_ratio {gear_ratio:g} but motor {motor} has a "
            f"{drive.gearbox.ratio:g}:1 gearbox"
        )
    return drive
