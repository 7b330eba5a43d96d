"""The controller packages (``generated/package/<kind>``) from Python, through ctypes.

For simulators written in Python (``examples/mujoco_cosim.py``) and for the tests: compiles
the package's two C files into a shared object once (``gcc``, the package's own strict
flags), and mirrors its structs from ``package.json``. Each call is one C call; the state
lives in the caller's ``State`` (the package has no globals).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np

from runtime.library import GENERATED, LibraryError

PACKAGES = GENERATED / "package"
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off"]
_D = ctypes.c_double


def _array(values, n: int):
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size != n:
        raise ValueError(f"expected {n} values, got {values.size}")
    return (_D * n)(*values)


class Package:
    """A controller package, compiled and loaded (double precision).

    ``kind``: ``paper`` or ``load_aware``. ``params(arm_nominal, ctrl, obstacle, world)``,
    ``measurement(q, q_dot)``: the structs; ``init``, ``step``, ``references``,
    ``measurement_from_quaternion`` (and for ``load_aware``: ``reference_state``,
    ``load_from_cables``, ``end_effector``): the API of ``acm_<kind>.h`` with NumPy arrays
    in and out.
    """

    def __init__(self, kind: str = "paper", build_dir: Path | None = None):
        folder = PACKAGES / kind
        info_path = folder / "package.json"
        if not info_path.exists():
            raise LibraryError(f"{info_path} not found: run `make codegen`")
        self.info = json.loads(info_path.read_text())
        sources = [folder / name for name in self.info["files"] if name.endswith(".c")]
        digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()[:16]
        build_dir = build_dir or GENERATED / "build"
        self.prefix = pre = self.info["prefix"]
        so = build_dir / f"lib{pre}-{digest}.so"
        if not so.exists():
            if shutil.which("gcc") is None:
                raise LibraryError("gcc not found: install gcc to build the controller package")
            build_dir.mkdir(parents=True, exist_ok=True)
            tmp = so.with_suffix(".tmp")
            cmd = ["gcc", *FLAGS, "-fPIC", "-shared", *map(str, sources), "-o", str(tmp), "-lm"]
            subprocess.run(cmd, check=True)
            tmp.replace(so)
        self.dll = ctypes.CDLL(str(so))
        sizes = dict(self.info["functions"][f"{pre}_agent_fn"]["inputs"])
        self.n_q, self.n_x = self.info["sizes"]["N_Q"], self.info["sizes"]["N_STATE"]
        self.n_agents = self.info["sizes"]["N_AGENTS"]
        self.n_estimates = self.info["sizes"]["N_ESTIMATES"]
        self.reference_inputs = dict(self.info["functions"][f"{pre}_references_fn"]["inputs"])
        self.n_load_ref = self.info["sizes"]["N_LOAD_REF"]
        n_q, n_x = self.n_q, self.n_x

        class Params(ctypes.Structure):
            _fields_ = [(k, _D * sizes[k]) for k in ("arm_nominal", "ctrl", "obstacle", "world")]

        class Measurement(ctypes.Structure):
            _fields_ = [("q", _D * n_q), ("q_dot", _D * n_q)]

        class Reference(ctypes.Structure):
            _fields_ = [("p", _D * 3), ("v", _D * 3), ("a", _D * 3)]

        class Command(ctypes.Structure):
            _fields_ = [("thrust", _D), ("torque", _D * 3), ("joint_torque", _D * 3)]

        class State(ctypes.Structure):
            _fields_ = [("x", _D * n_x), ("yaw", _D)]

        self.Params, self.Measurement, self.Reference = Params, Measurement, Reference
        self.Command, self.State = Command, State
        ptr = ctypes.c_void_p
        self._fn = {
            name: getattr(self.dll, f"{pre}_{name}")
            for name in ("step", "init", "references", "measurement_from_quaternion")
        }
        self._fn["step"].argtypes = [ptr] * 4 + [_D, ptr]
        self._fn["init"].argtypes = [ptr] * 3
        self._fn["measurement_from_quaternion"].argtypes = [ptr] * 7
        self._fn["measurement_from_quaternion"].restype = None
        n = self.n_agents
        if kind == "paper":
            self._fn["references"].argtypes = [ptr] * 3
        else:
            n_filter = self.info["sizes"]["N_FILTER"]

            class ReferenceState(ctypes.Structure):
                _fields_ = [("filter", _D * n_filter)]

            class LoadMeasurement(ctypes.Structure):
                _fields_ = [("position", _D * (3 * n)), ("velocity", _D * (3 * n))]

            self.ReferenceState, self.LoadMeasurement = ReferenceState, LoadMeasurement
            self._fn["references"].argtypes = [ptr] * 5 + [_D, ptr]
            for name, n_args in (("reference_init", 1), ("load_from_cables", 7),
                                 ("end_effector", 4)):  # fmt: skip
                self._fn[name] = getattr(self.dll, f"{pre}_{name}")
                self._fn[name].argtypes = [ptr] * n_args
                self._fn[name].restype = None

    def params(self, arm_nominal, ctrl, obstacle, world):
        """One agent's parameter struct from its packed vectors."""
        p = self.Params()
        for name, values in zip(
            ("arm_nominal", "ctrl", "obstacle", "world"), (arm_nominal, ctrl, obstacle, world),
            strict=True,
        ):  # fmt: skip
            getattr(p, name)[:] = _array(values, len(getattr(p, name)))
        return p

    def measurement(self, q, q_dot):
        """A measurement struct from ``q``, ``q_dot`` (9 each)."""
        m = self.Measurement()
        m.q[:], m.q_dot[:] = _array(q, self.n_q), _array(q_dot, self.n_q)
        return m

    def init(self, measurement, estimates):
        """A new controller state at rest (``acm_paper_init``); raises on a non-finite one."""
        s = self.State()
        code = self._fn["init"](
            ctypes.byref(s), ctypes.byref(measurement), _array(estimates, self.n_estimates)
        )
        if code:
            raise ValueError(f"{self.prefix}_init returned {code}")
        return s

    def step(self, state, params, measurement, reference, dt: float):
        """One period: returns ``(code, command)``; ``state`` is advanced when code is 0."""
        u = self.Command()
        code = self._fn["step"](
            ctypes.addressof(state), ctypes.addressof(params), ctypes.addressof(measurement),
            ctypes.addressof(reference), float(dt), ctypes.addressof(u),
        )  # fmt: skip
        return code, u

    def references(self, load_ref, load):
        """Each agent's end-effector reference (6) from the load's (``acm_paper_references``)."""
        refs = (self.Reference * self.n_agents)()
        code = self._fn["references"](
            _array(load_ref, self.n_load_ref), _array(load, self.reference_inputs["load"]), refs
        )
        if code:
            raise ValueError(f"{self.prefix}_references returned {code}")
        return refs

    def reference_state(self):
        """The load-aware generator's state at rest (``acm_load_aware_reference_init``)."""
        state = self.ReferenceState()
        self._fn["reference_init"](ctypes.byref(state))
        return state

    def load_aware_references(self, state, load_aware, world, load_ref, measured, dt: float):
        """``(code, references)``; ``state`` advanced by ``dt`` when code is 0."""
        refs = (self.Reference * self.n_agents)()
        code = self._fn["references"](
            ctypes.byref(state), _array(load_aware, self.reference_inputs["load_aware"]),
            _array(world, self.reference_inputs["world"]), _array(load_ref, self.n_load_ref),
            ctypes.byref(measured), float(dt), refs,
        )  # fmt: skip
        return code, refs

    def load_from_cables(self, load_aware, world, ee, ee_velocity, direction, direction_rate):
        """The attachment points from the cables' directions, ``(3, N)`` arrays in."""
        m = self.LoadMeasurement()
        n3 = 3 * self.n_agents
        self._fn["load_from_cables"](
            _array(load_aware, self.reference_inputs["load_aware"]),
            _array(world, self.reference_inputs["world"]),
            *(_array(np.asarray(a, float).T, n3)
              for a in (ee, ee_velocity, direction, direction_rate)),
            ctypes.byref(m),
        )  # fmt: skip
        return m

    def end_effector(self, params, measurement) -> tuple[np.ndarray, np.ndarray]:
        """An agent's end-effector position and velocity from its measurement."""
        pos, vel = (_D * 3)(), (_D * 3)()
        self._fn["end_effector"](ctypes.byref(params), ctypes.byref(measurement), pos, vel)
        return np.array(pos), np.array(vel)

    def measurement_from_quaternion(self, position, velocity, quat, omega_body, joints, rates):
        """The controller's coordinates of a robot's state estimate (quaternion w, x, y, z)."""
        m = self.Measurement()
        self._fn["measurement_from_quaternion"](
            _array(position, 3), _array(velocity, 3), _array(quat, 4), _array(omega_body, 3),
            _array(joints, 3), _array(rates, 3), ctypes.byref(m),
        )  # fmt: skip
        return m
