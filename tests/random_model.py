"""Seeded random physical parameters and gains for the tests, chosen to be non-degenerate.

Table I's values hide bugs behind symmetries (isotropic 0.03 kg m^2 links, centres of mass at
mid-link, equal cables, c1 = c2, ...). Every draw here breaks them:

* principal inertias from three distinct second moments ``s`` (``I_x = s_y + s_z``, ...), so
  they are positive, physical (triangle inequality) and anisotropic (ratios >= 1.2);
* centre-of-mass fractions ``0.5 +- [0.12, 0.35]``, never mid-link;
* unequal link lengths, a mount off the body's axes, unequal cables;
* gains drawn per axis and per loop, so that no two are equal.

``RANGES`` states every range (reported in docs/testing.md).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from runtime.scenario.params import (
    ArmParams,
    ControllerGains,
    DesignTruthParams,
    LoadParams,
    UavParams,
    pack,
)

RANGES = {
    "uav.mass_kg": (0.6, 1.4),
    "uav.inertia second moments [kg m^2]": (0.5e-3, 1.5e-3),
    "arm.link_mass_kg": (0.05, 0.25),
    "arm.link_length_m": ((0.30, 0.45), (0.15, 0.28), (0.10, 0.22)),
    "arm.com_fraction": ((0.15, 0.38), (0.62, 0.85)),
    "arm.link inertia second moments [kg m^2]": (2e-4, 4e-3),
    "arm.mount_m": ((-0.06, 0.06), (-0.06, 0.06), (-0.15, -0.04)),
    "load.mass_kg": (0.05, 0.4),
    "load.length_m": (1.6, 2.4),
    "load.cable_length_m": ((0.40, 0.55), (0.60, 0.80)),
    "controller.c1, c2, nsb_gain (per axis)": (0.5, 3.0),
    "controller.c_att (each)": (2.0, 15.0),
    "controller adaptation rates (log-uniform)": (0.1, 10.0),
}


def anisotropic_inertia(rng: np.random.Generator, low: float, high: float) -> tuple:
    """Principal moments ``(s_y + s_z, s_x + s_z, s_x + s_y)`` of distinct second moments."""
    s = rng.uniform(low, high) * rng.permutation([1.0, 2.0, 4.0]) * rng.uniform(0.9, 1.1, 3)
    moments = (s[1] + s[2], s[0] + s[2], s[0] + s[1])
    assert max(moments) / min(moments) >= 1.2
    return tuple(float(v) for v in moments)


def random_uav(rng: np.random.Generator) -> UavParams:
    """A quadrotor body with an anisotropic inertia."""
    lo, hi = RANGES["uav.inertia second moments [kg m^2]"]
    return UavParams(
        mass_kg=float(rng.uniform(*RANGES["uav.mass_kg"])),
        inertia_kg_m2=anisotropic_inertia(rng, lo, hi),
    )


def random_arm(rng: np.random.Generator) -> ArmParams:
    """An arm with unequal links, off-centre centres of mass and a mount off the axes."""
    lo, hi = RANGES["arm.link inertia second moments [kg m^2]"]
    fractions = [
        float(rng.uniform(*RANGES["arm.com_fraction"][int(rng.integers(2))])) for _ in range(3)
    ]
    return ArmParams(
        link_mass_kg=tuple(float(v) for v in rng.uniform(*RANGES["arm.link_mass_kg"], 3)),
        link_length_m=tuple(float(rng.uniform(*r)) for r in RANGES["arm.link_length_m"]),
        com_fraction=tuple(fractions),
        link_inertia_kg_m2=tuple(anisotropic_inertia(rng, lo, hi) for _ in range(3)),
        mount_m=tuple(float(rng.uniform(*r)) for r in RANGES["arm.mount_m"]),
    )


def random_load(rng: np.random.Generator) -> LoadParams:
    """A bar on two cables of different lengths (which one is longer is drawn too)."""
    cables = [float(rng.uniform(*r)) for r in RANGES["load.cable_length_m"]]
    if rng.integers(2):
        cables.reverse()
    return LoadParams(
        mass_kg=float(rng.uniform(*RANGES["load.mass_kg"])),
        length_m=float(rng.uniform(*RANGES["load.length_m"])),
        cable_length_m=tuple(cables),
    )


def _log_uniform(rng: np.random.Generator, scale: float, n: int) -> tuple:
    lo, hi = RANGES["controller adaptation rates (log-uniform)"]
    return tuple(float(v) for v in scale * np.exp(rng.uniform(np.log(lo), np.log(hi), n)))


def random_gains(rng: np.random.Generator, **changes) -> ControllerGains:
    """Controller gains with every gain different (per axis, per loop); ``changes`` override."""
    k = RANGES["controller.c1, c2, nsb_gain (per axis)"]
    gains = ControllerGains(
        c1=tuple(float(v) for v in rng.uniform(*k, 3)),
        c2=tuple(float(v) for v in rng.uniform(*k, 3)),
        c_att=tuple(float(v) for v in rng.uniform(*RANGES["controller.c_att (each)"], 6)),
        gamma_m=_log_uniform(rng, 0.1, 1)[0],
        gamma_inertia=_log_uniform(rng, 1.0, 3),
        gamma_theta=_log_uniform(rng, 1e4, 3),
        gamma_force=_log_uniform(rng, 1.0, 3),
        gamma_torque=_log_uniform(rng, 5.0, 3),
        nsb_gain=tuple(float(v) for v in rng.uniform(*k, 3)),
        arm_lambda=float(rng.uniform(*k)),
        arm_kd=float(rng.uniform(*k)),
        arm_gamma=_log_uniform(rng, 1.0, 3),
        arm_gamma_tip=_log_uniform(rng, 1.0, 1)[0],
    )
    return dataclasses.replace(gains, **changes)


def random_truth(rng: np.random.Generator) -> DesignTruthParams:
    """Unknowns of the design model: anisotropic inertia, disturbances on every axis."""
    return DesignTruthParams(
        mass_kg=float(rng.uniform(0.8, 1.6)),
        inertia_kg_m2=anisotropic_inertia(rng, 0.8e-3, 2e-3),
        force_n=tuple(float(v) for v in rng.normal(scale=0.5, size=3)),
        torque_n_m=tuple(float(v) for v in rng.normal(scale=0.05, size=3)),
        tip_load_n=float(rng.uniform(0.1, 1.0)),
    )


def vector(lib, name: str, obj) -> np.ndarray:
    """``obj`` (a params dataclass) packed as the library's parameter vector ``name``."""
    return pack(lib.parameter_fields(name), obj.fields(), name)


def per_agent(lib, name: str, objs: list) -> np.ndarray:
    """Per-agent parameter vectors as a Fortran ``(size, n_agents)`` matrix."""
    return np.asfortranarray(np.column_stack([vector(lib, name, o) for o in objs]))
