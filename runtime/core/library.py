"""Load ``generated/libacm.so`` through its manifest and call its functions from numpy.

Two ways to call a function:

* ``lib.function(name)(**inputs)`` allocates outputs and returns a dict of arrays;
* ``lib.function(name).bind(inputs, outputs)`` fixes the pointers to preallocated
  arrays once and returns a zero-argument callable for loops (no allocation per call).

Arrays follow CasADi's column-major storage: an ``(r, c)`` input or output is an
``(r, c)`` numpy array in Fortran order (a column vector is a 1-D array of length r).
"""

from __future__ import annotations

import ctypes
import fcntl
import hashlib
import json
import os
import subprocess
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
GENERATED = ROOT / "generated"

_DPP = ctypes.POINTER(ctypes.POINTER(ctypes.c_double))
_SIGNATURE = [
    _DPP,
    _DPP,
    ctypes.POINTER(ctypes.c_longlong),
    ctypes.POINTER(ctypes.c_double),
    ctypes.c_int,
]


class LibraryError(RuntimeError):
    """The generated library is missing, stale or does not match this machine."""


def _source_hash(root: Path, files: list[str]) -> str:
    # Same rule as codegen/sources.py, restated from the manifest's "source_hash_rule".
    h = hashlib.sha256()
    for rel in files:
        path = root / rel
        if not path.exists():
            return "missing:" + rel
        h.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def _current_sources(root: Path, dirs: list[str]) -> list[str]:
    # the manifest names the folders (codegen/sources.py); a new file there makes it stale
    files = []
    for d in dirs:
        for pattern in ("*.py", "templates/*"):  # the C templates of the controller package
            files += [p.relative_to(root).as_posix() for p in (root / d).rglob(pattern)]
    return sorted(files)


@dataclass(frozen=True)
class Port:
    """One input or output of a generated function."""

    name: str
    shape: tuple[int, int]

    @property
    def size(self) -> int:
        """Number of doubles."""
        return self.shape[0] * self.shape[1]

    def array(self) -> np.ndarray:
        """A zeroed array of this port's shape (1-D for a column vector)."""
        if self.shape[1] == 1:
            return np.zeros(self.shape[0])
        return np.zeros(self.shape, order="F")


class Function:
    """One generated C function, callable from numpy."""

    def __init__(self, lib: ctypes.CDLL, entry: dict):
        self.name: str = entry["name"]
        self.inputs = [Port(p["name"], tuple(p["shape"])) for p in entry["inputs"]]
        self.outputs = [Port(p["name"], tuple(p["shape"])) for p in entry["outputs"]]
        self._fn = getattr(lib, self.name)
        self._fn.argtypes = _SIGNATURE
        self._fn.restype = ctypes.c_int
        work = getattr(lib, f"{self.name}_work")
        sizes = [ctypes.c_longlong() for _ in range(4)]
        work(*[ctypes.byref(s) for s in sizes])
        self._sz_arg, self._sz_res, sz_iw, sz_w = (s.value for s in sizes)
        self._iw = (ctypes.c_longlong * max(sz_iw, 1))()
        self._w = (ctypes.c_double * max(sz_w, 1))()

    def input_names(self) -> list[str]:
        """Names of the inputs, in order."""
        return [p.name for p in self.inputs]

    def _check(self, port: Port, arr: np.ndarray, what: str) -> np.ndarray:
        if arr.dtype != np.float64 or arr.size != port.size:
            raise ValueError(
                f"{self.name}: {what} {port.name!r} needs {port.size} float64 values "
                f"(shape {port.shape}), got {arr.dtype} of size {arr.size}"
            )
        if not (arr.flags.f_contiguous or arr.flags.c_contiguous and arr.ndim == 1):
            raise ValueError(
                f"{self.name}: {what} {port.name!r} must be contiguous (Fortran order)"
            )
        return arr

    def bind(self, inputs: list[np.ndarray], outputs: list[np.ndarray]) -> Bound:
        """Fix pointers to ``inputs`` and ``outputs`` once; return a fast zero-argument call.

        The caller keeps the arrays alive and writes new inputs into them in place, or aims
        a port at another array with :meth:`Bound.point`.
        """
        inputs = [self._check(p, a, "input") for p, a in zip(self.inputs, inputs, strict=True)]
        outputs = [self._check(p, a, "output") for p, a in zip(self.outputs, outputs, strict=True)]
        arg = (ctypes.POINTER(ctypes.c_double) * max(self._sz_arg, 1))()
        res = (ctypes.POINTER(ctypes.c_double) * max(self._sz_res, 1))()
        for i, a in enumerate(inputs):
            arg[i] = a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        for i, a in enumerate(outputs):
            res[i] = a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        return Bound(self, arg, res, inputs + outputs)

    def __call__(self, *args: np.ndarray, **kwargs: np.ndarray) -> dict[str, np.ndarray]:
        """Evaluate with inputs by position or name; returns ``{output name: array}``."""
        values = dict(zip(self.input_names(), args, strict=False))
        values.update(kwargs)
        unknown = set(values) - set(self.input_names())
        if unknown:
            raise TypeError(f"{self.name}: unknown inputs {sorted(unknown)}")
        missing = [n for n in self.input_names() if n not in values]
        if missing:
            raise TypeError(f"{self.name}: missing inputs {missing}")
        ins = [
            np.asfortranarray(
                np.asarray(values[p.name], dtype=np.float64).reshape(p.shape, order="F")
            )
            for p in self.inputs
        ]
        ins = [
            a.reshape(-1, order="F") if p.shape[1] == 1 else a
            for p, a in zip(self.inputs, ins, strict=True)
        ]
        outs = [p.array() for p in self.outputs]
        self.bind(ins, outs)()
        return {p.name: a for p, a in zip(self.outputs, outs, strict=False)}


class Bound:
    """A generated function with its pointers fixed: ``bound()`` evaluates it."""

    def __init__(self, fn: Function, arg, res, arrays: list[np.ndarray]):
        self._fn, self._arg, self._res = fn, arg, res
        self._ports = {p.name: (i, p, arg) for i, p in enumerate(fn.inputs)}
        self._ports.update({p.name: (i, p, res) for i, p in enumerate(fn.outputs)})
        self._keep = {p.name: a for p, a in zip(fn.inputs + fn.outputs, arrays, strict=True)}
        self._call, self._iw, self._w = fn._fn, fn._iw, fn._w

    def __call__(self) -> None:
        """Evaluate with the arrays pointed at; raises if the function reports an error."""
        if self._call(self._arg, self._res, self._iw, self._w, 0) != 0:
            raise RuntimeError(f"{self._fn.name} returned an error")

    def point(self, name: str, array: np.ndarray) -> None:
        """Aim port ``name`` at ``array`` (checked as by ``bind``; a contiguous view is fine).

        Lets a caller hand the function successive batches of one large array without
        copying them; the array stays alive while it is pointed at.
        """
        i, port, table = self._ports[name]
        self._fn._check(port, array, "input" if table is self._arg else "output")
        table[i] = array.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._keep[name] = array


class Library:
    """The compiled library with its manifest, checked against the sources."""

    def __init__(self, directory: Path = GENERATED, root: Path = ROOT, check_sources: bool = True):
        manifest_path = directory / "manifest.json"
        if not manifest_path.exists():
            raise LibraryError(f"{manifest_path} not found: run `make codegen`")
        self.directory = Path(directory)
        self.manifest: dict = json.loads(manifest_path.read_text())
        path = directory / self.manifest["library"]
        if not path.exists():
            raise LibraryError(f"{path} not found: run `make codegen`")
        if check_sources:
            files = _current_sources(root, self.manifest["hashed_dirs"])
            if (
                files != self.manifest["hashed_files"]
                or _source_hash(root, files) != self.manifest["source_hash"]
            ):
                raise LibraryError(
                    f"{manifest_path} is stale (symbolic/ or codegen/ changed): run `make codegen`"
                )
        self._lib = ctypes.CDLL(str(path))
        get_hash = self._lib.acm_source_hash
        get_hash.restype = ctypes.c_char_p
        lib_hash = get_hash().decode()
        if lib_hash != self.manifest["source_hash"]:
            raise LibraryError(f"{path} does not match {manifest_path}: run `make codegen`")
        try:
            installed = metadata.version("casadi")
        except metadata.PackageNotFoundError:
            installed = None
        if installed is not None and installed != self.manifest["casadi_version"]:
            raise LibraryError(
                f"{manifest_path} was generated with CasADi {self.manifest['casadi_version']}, "
                f"installed is {installed}: reinstall the pinned version or run `make codegen`"
            )
        self._entries = {f["name"]: f for f in self.manifest["functions"]}
        self._cache: dict[str, Function] = {}

    @property
    def function_names(self) -> list[str]:
        """Every function in the library."""
        return list(self._entries)

    def function(self, name: str) -> Function:
        """The function called ``name``."""
        if name not in self._entries:
            raise KeyError(f"no generated function {name!r}; known: {', '.join(self._entries)}")
        if name not in self._cache:
            self._cache[name] = Function(self._lib, self._entries[name])
        return self._cache[name]

    def parameter_fields(self, vector: str) -> list[str]:
        """Field names of parameter vector ``vector``, in order."""
        return [f["name"] for f in self.manifest["parameter_vectors"][vector]["fields"]]


def team_directory(kind: str, n_agents: int, generated: Path = GENERATED) -> Path:
    """The folder of the team library of family ``kind`` for ``n_agents`` agents."""
    return generated / "team" / f"{kind}-n{n_agents}"


def team_library(kind: str, n_agents: int, build: bool = True) -> Library:
    """The library of family ``kind`` for a team of ``n_agents``, built on first use.

    ``make codegen`` builds those the repository's scenarios fly; another, or one whose
    sources changed since (a stale manifest), is generated and compiled here once (up to a
    minute) into its own hash-stamped folder: a stale library is never used. ``build=False``
    raises LibraryError instead.
    """
    return _built_on_first_use(
        team_directory(kind, n_agents),
        ["team", "team-build", f"KIND={kind}", f"AGENTS={n_agents}"],
        f"{kind} for {n_agents} agents",
        build,
    )


def batch_directory(kind: str, runs: int, generated: Path = GENERATED) -> Path:
    """The folder of the batch library of family ``kind`` for ``runs`` runs in one loop."""
    return generated / "batch" / f"{kind}-r{runs}"


def batch_library(kind: str, runs: int, build: bool = True) -> Library:
    """The library of ``runs`` runs of family ``kind`` in one loop, built on first use.

    As ``team_library``: generated and compiled here once into its own hash-stamped folder
    (``make batch-build FAMILY=kind RUNS=runs``); ``build=False`` raises LibraryError.
    """
    return _built_on_first_use(
        batch_directory(kind, runs),
        ["batch-build", "batch-build", f"FAMILY={kind}", f"RUNS={runs}"],
        f"{runs} runs of {kind} in one loop",
        build,
    )


def adjoint_directory(kind: str, generated: Path = GENERATED) -> Path:
    """The folder of the gradient library of family ``kind``."""
    return generated / "adjoint" / kind


def adjoint_library(kind: str, build: bool = True) -> Library:
    """The gradient of family ``kind``'s runs (``runtime.core.adjoint``), built on first use.

    As ``team_library`` (``make adjoint-build FAMILY=kind``); ``build=False`` raises
    LibraryError.
    """
    return _built_on_first_use(
        adjoint_directory(kind),
        ["adjoint-build", "adjoint-build", f"FAMILY={kind}"],
        f"the gradient of {kind}'s runs",
        build,
    )


def _built_on_first_use(folder: Path, make: list[str], what: str, build: bool) -> Library:
    """The library in ``folder``, or built there once by ``make`` and then loaded.

    ``make``: the make target a user runs, the target this runs, and their variables.
    """
    user_target, target, *variables = make
    try:
        return Library(folder)
    except LibraryError as exc:
        if not build:
            raise LibraryError(f"{exc} (make {user_target} {' '.join(variables)})") from None
    folder.parent.mkdir(parents=True, exist_ok=True)
    # one build at a time per folder: processes that need the same library (test workers,
    # study workers) wait for the first one's, then load it
    with open(folder.parent / f".{folder.name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            return Library(folder)
        except LibraryError:
            return _build(folder, target, variables, what)


def _build(folder: Path, target: str, variables: list[str], what: str) -> Library:
    print(f"building {what} into {folder} (once; up to a minute) ...", file=sys.stderr, flush=True)
    cmd = ["make", "-s", "-j2", "--no-print-directory", target, *variables]
    cmd.append(f"PY={sys.executable}")
    env = {**os.environ, "MAKEFLAGS": ""}
    done = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if done.returncode != 0:
        tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["no output"]
        raise LibraryError(f"building {folder} failed ({' '.join(cmd)}): {tail[0]}")
    return Library(folder)
