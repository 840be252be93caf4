"""ctypes mirror of motor_models/csrc/rigid_body.h's arm_params_t: a SerialChain as the C rigid-body
code (shared by sim_device's arm plant and the host's impedance controller) takes it."""

from __future__ import annotations

import ctypes
from ctypes import c_double, c_uint32

from motor_models.kinematics import MODIFIED, SerialChain

ARM_MAX_JOINTS = 6

_V6 = c_double * ARM_MAX_JOINTS


class ArmParams(ctypes.Structure):
    """arm_params_t."""

    _fields_ = [
        ("n", c_uint32),
        ("modified", c_uint32),
        ("a", _V6),
        ("alpha", _V6),
        ("d", _V6),
        ("theta_offset", _V6),
        ("prismatic", c_uint32 * ARM_MAX_JOINTS),
        ("mass_kg", _V6),
        ("com_m", (c_double * 3) * ARM_MAX_JOINTS),
        ("inertia_kg_m2", ((c_double * 3) * 3) * ARM_MAX_JOINTS),
        ("tool", (c_double * 4) * 4),
        ("gravity_m_s2", c_double * 3),
    ]

    @classmethod
    def from_chain(cls, chain: SerialChain) -> ArmParams:
        if chain.n > ARM_MAX_JOINTS:
            raise ValueError(f"{chain.name or 'chain'} has {chain.n} joints; the C arm holds at "
                             f"most {ARM_MAX_JOINTS}")
        p = cls(n=chain.n, modified=int(chain.convention == MODIFIED))
        for i, lk in enumerate(chain.links):
            p.a[i], p.alpha[i], p.d[i], p.theta_offset[i] = lk.a, lk.alpha, lk.d, lk.theta_offset
            p.prismatic[i] = int(lk.prismatic)
            p.mass_kg[i] = lk.mass_kg
            p.com_m[i][:] = lk.com_m
            for r in range(3):
                p.inertia_kg_m2[i][r][:] = lk.inertia_kg_m2[r]
        for r in range(4):
            p.tool[r][:] = [float(v) for v in chain.tool[r]]
        p.gravity_m_s2[:] = chain.gravity_m_s2
        return p


__all__ = ["ARM_MAX_JOINTS", "ArmParams"]
