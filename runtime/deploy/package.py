"""The controller packages (``generated/package/<kind>``) from Python, through ctypes.

For simulators written in Python (``examples/mujoco_cosim.py``) and for the tests: compiles
the package's two C files into a shared object once (``gcc``, the package's own strict
flags), and mirrors its structs from ``package.json``. Each call is one C call; the state
lives in the caller's ``State`` (the package has no globals).

``python -m runtime.package SCENARIO [--out FILE]`` writes a scenario's parameters as a C
file for its controller's package (``c_parameters``).
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import shutil
import subprocess
from pathlib import Path

import numpy as np

from runtime.core.library import GENERATED, LibraryError

PACKAGES = GENERATED / "package"
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off"]
_D = ctypes.c_double


def _array(values, n: int):
    values = np.asarray(values, dtype=float).reshape(-1)
    if values.size != n:
        raise ValueError(f"expected {n} values, got {values.size}")
    return (_D * n)(*values)


#: The vectors of one agent's parameter struct, in its order.
AGENT_VECTORS = ("arm_nominal", "ctrl", "obstacle", "world")


def agent_vectors(params: dict, i: int) -> list[np.ndarray]:
    """Agent ``i``'s ``AGENT_VECTORS`` from packed scenario parameters.

    Per-agent vectors are the columns; shared ones are plain vectors.
    """
    out = []
    for name in AGENT_VECTORS:
        a = np.asarray(params[name], dtype=float)
        out.append(a[:, i] if a.ndim == 2 else a.reshape(-1))
    return out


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

        # the load-aware agent's references also carry the collocated path's part
        more = ["arm_v", "arm_a"] if "arm_v_d" in sizes else []

        class Reference(ctypes.Structure):
            _fields_ = [(k, _D * 3) for k in ("p", "v", "a", *more)]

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
            self._fn["references"].argtypes = [ptr] * 7 + [_D, ptr]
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

    def load_aware_references(
        self, state, params, load_aware, world, load_ref, measured, agents, dt: float
    ):
        """``(code, references)``; ``state`` advanced by ``dt`` when code is 0.

        ``params``, ``agents``: each agent's parameter and measurement structs, in order.
        """
        refs = (self.Reference * self.n_agents)()
        params_arr = (self.Params * self.n_agents)(*params)
        agents_arr = (self.Measurement * self.n_agents)(*agents)
        code = self._fn["references"](
            ctypes.byref(state), params_arr,
            _array(load_aware, self.reference_inputs["load_aware"]),
            _array(world, self.reference_inputs["world"]), _array(load_ref, self.n_load_ref),
            ctypes.byref(measured), agents_arr, float(dt), refs,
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


def c_parameters(sc, lib) -> str:
    """A C file of scenario ``sc``'s parameters for its controller's package.

    ``<prefix>_scenario_params[N]`` (each agent's struct), ``..._estimates[N][...]`` (the
    initial estimates) and the reference generator's vector (``..._load`` or
    ``..._load_aware``), every value written exactly (17 significant digits) with its field
    name and unit beside it.
    """
    kind = sc.controller
    if kind not in PACKAGES_KINDS:
        raise ValueError(f"controller = {kind!r} has no C package (expected one of "
                         f"{', '.join(PACKAGES_KINDS)})")  # fmt: skip
    pre = f"acm_{kind}"
    up = pre.upper()
    p = sc.param_arrays(lib.parameter_fields)
    n = len(sc.agents)

    def vector(name: str, values, indent: str) -> str:
        fields = lib.manifest["parameter_vectors"][name]["fields"]
        values = np.asarray(values, float).reshape(-1)
        rows = [f"{indent}{float(v)!r}, /* {f['name']} [{f['unit']}] */"
                for f, v in zip(fields, values, strict=True)]  # fmt: skip
        return "{\n" + "\n".join(rows) + f"\n{indent[:-4]}}}"

    agents = []
    for i in range(n):
        parts = [vector(k if k != "arm_nominal" else "arm", v, " " * 12)
                 for k, v in zip(AGENT_VECTORS, agent_vectors(p, i), strict=True)]  # fmt: skip
        agents.append(
            f"    {{ /* agent {i + 1} */\n        " + ",\n        ".join(parts) + "\n    }"
        )
    estimates = ",\n".join(
        "    {" + ", ".join(repr(float(v)) for v in a.initial.estimates()) + "}" for a in sc.agents
    )
    ref_name = "load" if kind == "paper" else "load_aware"
    return (
        f"/* The parameters of {sc.path.name} for {pre} (python -m runtime.package). */\n"
        f'#include "{pre}.h"\n\n'
        f"const {pre}_params {pre}_scenario_params[{up}_N_AGENTS] = {{\n"
        + ",\n".join(agents)
        + "\n};\n\n"
        f"/* initial estimates, in the order of the {up}_STATE_* indices from M_HAT */\n"
        f"const acm_real {pre}_scenario_estimates[{up}_N_AGENTS][{up}_N_ESTIMATES] = {{\n"
        f"{estimates}\n}};\n\n"
        f"const acm_real {pre}_scenario_{ref_name}[{up}_N_{ref_name.upper()}] = "
        + vector(ref_name, p[ref_name], " " * 4)
        + ";\n"
    )


PACKAGES_KINDS = ("paper", "load_aware")


def main(argv: list[str] | None = None) -> int:
    """``python -m runtime.package SCENARIO [--out FILE]``: the scenario's parameters in C."""
    import sys

    from runtime.core.library import Library
    from runtime.io.cli import CommandParser
    from runtime.scenario import ScenarioError, load_scenario

    parser = CommandParser(
        "python -m runtime.package",
        "Write a scenario's parameters as a C file for its controller's package "
        "(generated/package/<controller>): each agent's parameter struct, the initial "
        "estimates and the reference generator's vector.",
    )
    parser.add_argument(
        "scenario", type=Path, help="scenario file (paper or load_aware controller)"
    )
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario value (as for runtime.simulate)")  # fmt: skip
    parser.add_argument("--out", type=Path, default=None, help="C file to write (default: print)")
    args = parser.parse_args(argv)
    try:
        sc = load_scenario(args.scenario, args.set)
        text = c_parameters(sc, Library())
    except (ScenarioError, LibraryError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except ValueError as exc:
        print(f"error: {args.scenario}: controller: {exc}", file=sys.stderr)
        return 2
    if args.out is None:
        sys.stdout.write(text)
        return 0
    try:
        tmp = args.out.with_name(args.out.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(args.out)
    except OSError as exc:
        print(f"error: {args.out}: cannot write: {exc.strerror}", file=sys.stderr)
        return 2
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
