"""The simulated dual arm: the seed 002 robot descriptions (kinematics, gear ratios, encoders) plus
this study's arms.toml (placement, AT2's alpha_1, link masses, rotor inertias, friction, drives,
plate, sensor), assembled into one DualArmSetup.

Link inertias (assumed, arms.toml): link i is a solid cylinder of mass m_i and radius r_i from
its joint origin o_i to the next one o_{i+1} (in frame i of Craig's convention,
o_{i+1} = [a_i, -sin(alpha_i) d_{i+1}, cos(alpha_i) d_{i+1}]; the tool row for the last link),
    I_c = m (3 r^2 + L^2) / 12 (I - u u^T) + m r^2 / 2 u u^T,   u = (o_{i+1} - o_i) / L,
and a solid sphere, I_c = 2/5 m r^2 I, where L = 0. Arm A's link 6 carries the F/T sensor and
the plate, arm B's the pen; their inertias are added with the parallel-axis theorem.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from host.studies.dualarm.pair import ArmPair
from host.studies.dualarm.relative import rpy_matrix
from motor_models.kinematics import SerialChain
from motor_models.robot import builtin_robots, load_arm

ARMS_TOML = Path(__file__).with_name("arms.toml")
ARM_KEYS = ("A", "B")


class SetupError(ValueError):
    """arms.toml (or a robot description it names) lacks a value or holds a wrong one."""


@dataclass(frozen=True)
class Plate:
    """The acrylic plate on arm A: size (x, y, thickness) in m; its underside lies on Sigma_R."""

    size_m: tuple[float, float, float]
    mass_kg: float
    stiffness_N_m: float
    damping_N_s_m: float

    @property
    def surface_z_m(self) -> float:
        return self.size_m[2]

    @property
    def com_m(self) -> np.ndarray:
        """Centre of mass in Sigma_R."""
        return np.array([0.0, 0.0, self.size_m[2] / 2.0])


@dataclass(frozen=True)
class DualArmSetup:
    """Everything the plant and the controller are built from (joints 0-5 arm A, 6-11 arm B)."""

    pair: ArmPair
    q0_A: np.ndarray
    gear_ratio: np.ndarray
    counts_per_rev: np.ndarray
    torque_per_volt: np.ndarray
    coulomb_Nm: np.ndarray
    stiction_Nm: np.ndarray
    viscous_Nm_s_rad: np.ndarray
    stribeck_rad_s: np.ndarray
    plate: Plate
    force_resolution_N: float
    torque_resolution_Nm: float
    dac_bits: int
    dac_range_V: float

    @property
    def encoder_rad(self) -> np.ndarray:
        """One encoder count at the joint (rad)."""
        return 2.0 * math.pi / (self.counts_per_rev * self.gear_ratio)

    @property
    def tau_max_Nm(self) -> np.ndarray:
        return self.torque_per_volt * self.dac_range_V


def _get(table: dict, key: str, where: str, n: int | None = None):
    if key not in table:
        raise SetupError(f"{where}: missing {key}")
    value = table[key]
    if n is None:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SetupError(f"{where}: {key} = {value!r} is not a number")
        return float(value)
    if not isinstance(value, list) or len(value) != n:
        raise SetupError(f"{where}: {key} must be a list of {n} numbers")
    return np.array(value, dtype=float)


def _description_joints(robot: str) -> list[dict]:
    path = builtin_robots().get(robot)
    if path is None:
        raise SetupError(f"arms.toml names robot {robot!r}, which is not a built-in description")
    return tomllib.loads(path.read_text())["joint"]


def _rigid_sum(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about it of rigid parts (m, c, I_c) in one frame."""
    m = sum(p[0] for p in parts)
    c = sum(p[0] * np.asarray(p[1]) for p in parts) / m
    inertia = np.zeros((3, 3))
    for mk, ck, Ik in parts:
        d = np.asarray(ck) - c
        inertia += Ik + mk * (d @ d * np.eye(3) - np.outer(d, d))
    return m, c, inertia


def cylinder_inertia(mass: float, radius: float, span) -> np.ndarray:
    """Solid cylinder along `span` (its length and direction), about its centre; a sphere when
    the span is zero."""
    span = np.asarray(span, dtype=float)
    length = float(np.linalg.norm(span))
    if length < 1e-9:
        return 0.4 * mass * radius**2 * np.eye(3)
    u = span / length
    uu = np.outer(u, u)
    return mass * (3 * radius**2 + length**2) / 12.0 * (np.eye(3) - uu) + mass * radius**2 / 2 * uu


def _next_origins(chain: SerialChain) -> np.ndarray:
    """o_{i+1} in frame i for each link (Craig's convention), the tool origin for the last."""
    out = []
    for i in range(chain.n):
        if i + 1 < chain.n:
            nxt = chain.links[i + 1]
            out.append([nxt.a, -math.sin(nxt.alpha) * nxt.d, math.cos(nxt.alpha) * nxt.d])
        else:
            out.append(chain.tool[:3, 3])
    return np.array(out, dtype=float)


def _with_inertias(chain: SerialChain, mass, radius, end_load) -> SerialChain:
    """The chain with each link's cylinder (module docstring) and `end_load` parts (m, c, I_c in
    the end-effector frame) added to the last link."""
    spans = _next_origins(chain)
    links = []
    for i, lk in enumerate(chain.links):
        parts = [(mass[i], spans[i] / 2.0, cylinder_inertia(mass[i], radius[i], spans[i]))]
        if i == chain.n - 1:
            R, p = chain.tool[:3, :3], chain.tool[:3, 3]
            parts += [(m, p + R @ c, R @ Ic @ R.T) for m, c, Ic in end_load]
        m, c, Ic = _rigid_sum(parts)
        links.append(replace(lk, mass_kg=m, com_m=tuple(c),
                             inertia_kg_m2=tuple(tuple(r) for r in Ic)))
    return replace(chain, links=tuple(links))


def _box_inertia(mass: float, size) -> np.ndarray:
    x, y, z = size
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def _base(xyz, rpy_angles) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = rpy_matrix(rpy_angles)
    T[:3, 3] = xyz
    return T


def load_setup(path: str | Path = ARMS_TOML) -> DualArmSetup:
    """The DualArmSetup of an arms.toml (default: this study's)."""
    path = Path(path)
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise SetupError(f"cannot read {path}: {exc}") from None
    for section in ("placement", "arm", "plate", "sensor", "drive"):
        if section not in doc:
            raise SetupError(f"{path}: missing [{section}]")
    plate_t, sensor_t = doc["plate"], doc["sensor"]
    size = _get(plate_t, "size_m", f"{path} [plate]", 3)
    plate = Plate(tuple(size), _get(plate_t, "mass_kg", f"{path} [plate]"),
                  _get(plate_t, "stiffness_N_m", f"{path} [plate]"),
                  _get(plate_t, "damping_N_s_m", f"{path} [plate]"))
    sensor_mass = _get(sensor_t, "mass_kg", f"{path} [sensor]")
    # the sensor: a 30 mm thick disc of 50 mm radius below the plate (ATI Gamma's envelope)
    sensor_part = (sensor_mass, np.array([0.0, 0.0, -0.015]),
                   cylinder_inertia(sensor_mass, 0.05, [0.0, 0.0, 0.03]))
    plate_part = (plate.mass_kg, plate.com_m, _box_inertia(plate.mass_kg, size))

    chains, arrays = [], {k: [] for k in ("gear", "cpr", "kv", "arm", "fc", "fs", "fv", "vs")}
    q0_A = None
    for key in ARM_KEYS:
        t = doc["arm"].get(key)
        where = f"{path} [arm.{key}]"
        if t is None:
            raise SetupError(f"{path}: missing [arm.{key}]")
        robot = t.get("robot")
        chain = load_arm(robot)
        if "alpha_1_rad" in t:
            links = list(chain.links)
            links[1] = replace(links[1], alpha=_get(t, "alpha_1_rad", where))
            chain = replace(chain, links=tuple(links))
        n = chain.n
        joints = _description_joints(robot)
        gear = np.array([j["gear_ratio"] for j in joints], dtype=float)
        load = [sensor_part, plate_part] if key == "A" else [
            (_get(t, "tool_mass_kg", where), np.zeros(3), np.zeros((3, 3)))]
        chains.append(_with_inertias(chain, _get(t, "link_mass_kg", where, n),
                                     _get(t, "link_radius_m", where, n), load))
        arrays["gear"].append(gear)
        arrays["cpr"].append([j["counts_per_rev"] for j in joints])
        arrays["kv"].append(_get(t, "torque_per_volt_Nm_V", where, n))
        arrays["arm"].append(gear**2 * _get(t, "rotor_inertia_kg_m2", where, n))
        arrays["fc"].append(_get(t, "coulomb_Nm", where, n))
        arrays["fs"].append(_get(t, "stiction_Nm", where, n))
        arrays["fv"].append(_get(t, "viscous_Nm_s_rad", where, n))
        arrays["vs"].append(np.full(n, _get(t, "stribeck_rad_s", where)))
        if key == "A":
            q0_A = _get(t, "q0_rad", where, n)
    if np.any(np.concatenate(arrays["fs"]) < np.concatenate(arrays["fc"])):
        raise SetupError(f"{path}: stiction_Nm must not be below coulomb_Nm")
    pl = doc["placement"]
    bases = np.stack([np.eye(4), _base(_get(pl, "base_B_xyz_m", f"{path} [placement]", 3),
                                       _get(pl, "base_B_rpy_rad", f"{path} [placement]", 3))])
    pair = ArmPair(tuple(chains), bases, armature=np.array(arrays["arm"]),
                   gravity_m_s2=_get(pl, "gravity_m_s2", f"{path} [placement]", 3))
    flat = {k: np.concatenate(v).astype(float) for k, v in arrays.items()}
    drive = doc["drive"]
    return DualArmSetup(
        pair=pair, q0_A=q0_A, gear_ratio=flat["gear"], counts_per_rev=flat["cpr"],
        torque_per_volt=flat["kv"], coulomb_Nm=flat["fc"], stiction_Nm=flat["fs"],
        viscous_Nm_s_rad=flat["fv"], stribeck_rad_s=flat["vs"], plate=plate,
        force_resolution_N=_get(sensor_t, "force_resolution_N", f"{path} [sensor]"),
        torque_resolution_Nm=_get(sensor_t, "torque_resolution_Nm", f"{path} [sensor]"),
        dac_bits=int(_get(drive, "dac_bits", f"{path} [drive]")),
        dac_range_V=_get(drive, "dac_range_V", f"{path} [drive]"))
