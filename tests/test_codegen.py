"""The generated C: equal to CasADi, deterministic, standalone, and refused when stale."""

import functools
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from codegen.__main__ import groups
from runtime.core.library import Library, LibraryError

ROOT = Path(__file__).resolve().parent.parent
GENERATED = ROOT / "generated"
REL_TOL = 1e-12


@functools.cache
def all_functions():
    """Every Function of the main library, built once per test process (about 20 s)."""
    return tuple(f for funcs in groups().values() for f in funcs)


def checked_functions():
    # chunks compose the step: compared against per-step calls in test_closed_loop.py
    return [f for f in all_functions() if not f.name().endswith("_chunk")]


def random_inputs(f, vectors, rng):
    """Plausible inputs: default parameters within +-10 %, states of moderate size."""
    values = {}
    for i in range(f.n_in()):
        name, n = f.name_in(i), f.size1_in(i) * f.size2_in(i)
        per_agent = f.size2_in(i) == 2 and name in vectors["agents"]
        base = vectors["agents"][name] if per_agent else vectors.get(name)
        if base is not None and np.size(base) == n:
            values[name] = np.asfortranarray(base * rng.uniform(0.9, 1.1, np.shape(base)))
        elif name == "t":
            values[name] = np.array([rng.uniform(0, 60)])
        elif name == "dt":
            values[name] = np.array([1e-3])
        else:
            values[name] = rng.normal(scale=0.3, size=n)
            if f.size2_in(i) > 1:
                values[name] = np.asfortranarray(
                    values[name].reshape(f.size1_in(i), f.size2_in(i), order="F")
                )
    if "xc" in values:  # estimates near their physical values keep the thrust well defined
        values["xc"][11:15] = [1.2, 3.2e-3, 3.2e-3, 5e-3]
    # one agent, both, + the payload, + the load-aware references' correction filter
    if "x" in values and (values["x"].size == 46 or values["x"].size >= 92):
        for i, side in ((0, -1.0), (1, 1.0))[: min(values["x"].size // 46, 2)]:
            o = 46 * i
            x = values["x"].reshape(-1, order="F")  # a view of either layout
            # end-effectors about a bar's length apart: the cable geometry (7)-(8) exists
            x[o : o + 3] = [side + rng.normal(scale=0.02), rng.normal(scale=0.02), 2.0]
            x[o + 3 : o + 6] = rng.normal(scale=0.05, size=3)
            x[o + 6 : o + 9] = [0.0, -0.6, -0.3] + rng.normal(scale=0.05, size=3)
            x[o + 18 + 11 : o + 18 + 15] = [1.2, 3.2e-3, 3.2e-3, 5e-3]
        if values["x"].size >= 105:  # the swinging bar, near where its cables hold it
            quat = np.array([1.0, *rng.normal(scale=0.05, size=3)])
            values["x"][92:105] = [*rng.normal(scale=0.05, size=2), 0.75, *rng.normal(scale=0.1, size=3),
                                   *quat / np.linalg.norm(quat), *rng.normal(scale=0.2, size=3)]  # fmt: skip
            values["x"][105:] = rng.normal(scale=0.01, size=values["x"].size - 105)  # filter
    if "x_payload" in values:
        quat = rng.normal(size=4)
        values["x_payload"][6:10] = quat / np.linalg.norm(quat)
    if "ee_1" in values:  # keep the cable geometry of (7)-(8) inside its domain
        values["ee_1"] = np.array([-1.0, 0.0, 2.0]) + rng.normal(scale=0.05, size=3)
        values["ee_2"] = np.array([1.0, 0.0, 2.0]) + rng.normal(scale=0.05, size=3)
    return values


@pytest.mark.parametrize("func", checked_functions(), ids=lambda f: f.name())
def test_generated_c_equals_casadi(func, lib, vectors, rng):
    c_fun = lib.function(func.name())
    worst = 0.0
    for _ in range(10):
        ins = random_inputs(func, vectors, rng)
        ref = func.call({k: v for k, v in ins.items()})
        out = c_fun(**ins)
        for name, arr in out.items():
            r = np.asarray(ref[name]).reshape(arr.shape, order="F")
            assert np.all(np.isfinite(r)), f"{func.name()}:{name} not finite for these inputs"
            worst = max(worst, float(np.max(np.abs(arr - r) / (1 + np.abs(r)))))
    assert worst <= REL_TOL


def test_every_generated_function_is_in_the_manifest(lib):
    assert sorted(lib.function_names) == sorted(f.name() for f in all_functions())


CODEGEN = (".c", ".h", ".json", ".casadi")


def test_codegen_is_deterministic_and_matches_committed(tmp_path):
    """Regenerating twice gives byte-identical files, equal to what is committed.

    The two runs are separate processes, started together (their wall time is one run's).
    """
    runs = [
        subprocess.Popen(
            [sys.executable, "-m", "codegen", "--out", str(tmp_path / out)],
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        for out in ("a", "b")
    ]
    assert [r.wait() for r in runs] == [0, 0]

    def files(folder: Path) -> list[str]:  # the library's and the packages' (not team/, build/)
        paths = [*folder.glob("*.*"), *folder.glob("package/*/*.*")]
        return sorted(p.relative_to(folder).as_posix() for p in paths if p.suffix in CODEGEN)

    names = files(tmp_path / "a")
    assert names == files(tmp_path / "b")
    assert any(n.startswith("package/paper/") for n in names)
    assert names == files(GENERATED)
    for n in names:
        a = (tmp_path / "a" / n).read_bytes()
        assert a == (tmp_path / "b" / n).read_bytes(), n
        assert a == (GENERATED / n).read_bytes(), f"{n} differs from generated/: run make codegen"


@pytest.mark.parametrize("source", sorted(p.name for p in GENERATED.glob("*.c")))
def test_generated_c_compiles_standalone_strict(source, tmp_path):
    cmd = [
        "gcc",
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-O0",
        "-c",
        str(GENERATED / source),
        "-o",
        str(tmp_path / "x.o"),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[:2000]


def _copy_tree(tmp_path: Path) -> Path:
    root = tmp_path / "repo"
    for d in ("symbolic", "codegen"):
        shutil.copytree(ROOT / d, root / d, ignore=shutil.ignore_patterns("__pycache__"))
    (root / "generated").mkdir()
    shutil.copy(GENERATED / "manifest.json", root / "generated")
    shutil.copy(GENERATED / "libacm.so", root / "generated")
    return root


def test_copy_of_fresh_tree_loads(tmp_path):
    root = _copy_tree(tmp_path)
    assert "rotation_matrix" in Library(root / "generated", root=root).function_names


def test_stale_sources_are_refused(tmp_path):
    root = _copy_tree(tmp_path)
    path = root / "symbolic" / "rotations.py"
    path.write_text(path.read_text() + "\n# an edit\n")
    with pytest.raises(LibraryError, match=r"stale.*run `make codegen`"):
        Library(root / "generated", root=root)


def test_library_not_matching_manifest_is_refused(tmp_path):
    root = _copy_tree(tmp_path)
    m = root / "generated" / "manifest.json"
    text = m.read_text()
    good = Library(root / "generated", root=root).manifest["source_hash"]
    m.write_text(text.replace(good, "0" * 64))
    with pytest.raises(LibraryError, match="does not match.*make codegen"):
        Library(root / "generated", root=root, check_sources=False)


def test_missing_library_says_make_codegen(tmp_path):
    root = _copy_tree(tmp_path)
    (root / "generated" / "libacm.so").unlink()
    with pytest.raises(LibraryError, match="not found: run `make codegen`"):
        Library(root / "generated", root=root)


def test_merging_commuted_operands_is_exact():
    """``merge_commuted`` removes work and leaves every output bit-identical (1000 points)."""
    import casadi as ca

    from codegen.closed_loop import Plant
    from codegen.optimize import merge_commuted

    plant = Plant("paper")
    x_dot = plant.build(with_lyapunov=False)["x_dot"]
    exo = plant.exo
    ins = [plant.x, exo.load_ref, exo.wind, exo.noise, *plant.inputs.values()]
    f = ca.Function("paper_rhs_unmerged", ins, [x_dot], {"cse": True})
    g = merge_commuted(f)
    assert g.n_instructions() < 0.98 * f.n_instructions()
    rng = np.random.default_rng(3)
    finite = 0
    for _ in range(1000):
        args = [rng.uniform(0.1, 1.0, f.sparsity_in(i).shape) for i in range(f.n_in())]
        a, b = np.array(f(*args)), np.array(g(*args))
        assert np.array_equal(a, b, equal_nan=True)
        finite += int(np.isfinite(a).all())
    assert finite > 100  # the comparison ran on real numbers, not only on NaN


@pytest.mark.parametrize("lanes", [2, 4, 8])
def test_lanes_fmin_fmax_match_libm(tmp_path, lanes):
    """The vector fmin/fmax of codegen/lanes.py give libm's bits, NaN, inf and +-0 too, in
    every lane of every width."""
    from codegen.lanes import _MACRO, prelude

    m, v = _MACRO[lanes], f"acm_v{lanes}d"
    program = (
        "#include <math.h>\n#include <stdio.h>\n#include <string.h>\n"
        + prelude(lanes)
        + f"#define LANES {lanes}\ntypedef {v} vec;\n#define VMIN {m}_FMIN\n#define VMAX {m}_FMAX\n"
        + r"""
int main(void) {
  double v[] = {0.0, -0.0, 1.0, -1.0, NAN, INFINITY, -INFINITY, 1e-300, -2.5};
  int bad = 0, n = 9;
  for (int i = 0; i < n; ++i) for (int j = 0; j < n; ++j) {
    vec x, y;
    for (int k = 0; k < LANES; ++k) { x[k] = v[(i + k) % n]; y[k] = v[(j + 2 * k) % n]; }
    vec lo = VMIN(x, y), hi = VMAX(x, y);
    for (int k = 0; k < LANES; ++k) {
      double want[2] = {fmin(x[k], y[k]), fmax(x[k], y[k])}, got[2] = {lo[k], hi[k]};
      for (int e = 0; e < 2; ++e) {
        if (isnan(want[e]) && isnan(got[e])) continue;
        if (memcmp(&want[e], &got[e], sizeof(double)) != 0) ++bad;
      }
    }
  }
  printf("%d\n", bad);
  return 0;
}
"""
    )
    src = tmp_path / "minmax.c"
    src.write_text(program)
    exe = tmp_path / "minmax"
    # -fno-builtin: the comparison is with the C library's fmin, not the compiler's
    subprocess.run(
        ["gcc", "-std=c99", "-O0", "-fno-builtin", str(src), "-o", str(exe), "-lm"], check=True
    )
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "0"


@pytest.mark.parametrize(
    "name", ["paper_rhs", "paper_noiseless_rhs", "swing_rhs", "swing_noiseless_rhs"]
)
def test_two_lane_rhs_equals_the_whole_closed_loop(name, lib, vectors, rng):
    """The coupling + two-lane agent pair (C) against the closed loop written as one
    expression (``symbolic.closed_loop.paper_closed_loop`` or ``swing_closed_loop``,
    CasADi), with noise."""
    import casadi as ca

    from codegen.closed_loop import Plant

    plant = Plant(name.split("_")[0])
    exo = plant.exo
    ins = {"x": plant.x, "load_ref": exo.load_ref, "wind": exo.wind, "noise": exo.noise}
    ins.update(plant.inputs)
    whole = ca.Function(
        "whole", list(ins.values()), [plant.build(False)["x_dot"]], list(ins), ["x_dot"]
    )
    c_fun = lib.function(name)
    worst = 0.0
    for _ in range(20):
        args = random_inputs(whole, vectors, rng)
        if "noiseless" in name:
            args["noise"] = np.zeros((9, 2), order="F")
        else:
            args["noise"] = np.asfortranarray(rng.normal(scale=0.01, size=(9, 2)))
        ref = np.asarray(whole.call(args)["x_dot"]).ravel()
        out = c_fun(**{k: v for k, v in args.items() if k in c_fun.input_names()})["x_dot"]
        assert np.all(np.isfinite(ref))
        worst = max(worst, float(np.max(np.abs(out - ref) / (1 + np.abs(ref)))))
    assert worst <= REL_TOL


def _compile_shared(tmp_path, name: str, source: str, flags: tuple[str, ...] = ()):
    import ctypes

    c = tmp_path / f"{name}.c"
    c.write_text(source)
    so = tmp_path / f"lib{name}.so"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-O1",
            "-fPIC",
            "-shared",
            "-ffp-contract=off",
            *flags,
            str(c),
            "-o",
            str(so),
            "-lm",
        ],
        check=True,
    )
    return ctypes.CDLL(str(so))


def _call(lib, name: str, inputs: list[np.ndarray], n_out: list[int]) -> list[np.ndarray]:
    """Call a CasADi-convention C function ``name`` of ``lib`` on flat float64 inputs."""
    import ctypes

    dp = ctypes.POINTER(ctypes.c_double)
    sizes = [ctypes.c_longlong() for _ in range(4)]
    getattr(lib, f"{name}_work")(*[ctypes.byref(v) for v in sizes])
    n_arg, n_res, n_iw, n_w = (max(v.value, 1) for v in sizes)
    ins = [np.ascontiguousarray(a, dtype=np.float64) for a in inputs]
    outs = [np.zeros(n) for n in n_out]
    arg = (dp * n_arg)(*[a.ctypes.data_as(dp) for a in ins])
    res = (dp * n_res)(*[o.ctypes.data_as(dp) for o in outs])
    iw = (ctypes.c_longlong * n_iw)()
    w = (ctypes.c_double * n_w)()
    assert getattr(lib, name)(arg, res, iw, w, 0) == 0
    return outs


def test_two_lane_pair_is_bit_identical_to_the_scalar_agent_twice(tmp_path, vectors, rng):
    """The central claim of codegen/lanes.py: each lane does the scalar operations.

    The one-agent Function compiled as CasADi emits it, called once per agent, against the
    rewritten two-lane pair called once: every output bit equal (NaN payloads aside), on
    plausible and on extreme inputs (NaN, inf, signed zeros).
    """
    import casadi as ca

    from codegen import lanes

    all_functions()  # builds and registers the pairs
    single = lanes.single_of("paper_agent_pair")
    cg = ca.CodeGenerator("one.c", {"with_header": False})
    cg.add(single)
    one = _compile_shared(tmp_path, "one", cg.dump())
    pair_fn = next(f for f in all_functions() if f.name() == "paper_agent_pair")
    cg = ca.CodeGenerator("two.c", {"with_header": False})
    cg.add(pair_fn)
    two = _compile_shared(tmp_path, "two", lanes.install(cg.dump()))
    shared = {"world", "obstacle"}
    n_x = single.sparsity_out(0).nnz()
    finite = 0
    for case in range(30):
        lanes = []
        for _ in range(2):
            args = random_inputs(single, vectors, rng)
            flat = [
                np.asarray(args[single.name_in(i)], float).ravel(order="F")
                for i in range(single.n_in())
            ]
            if case % 10 == 9:  # extreme values in a few entries
                for a in flat:
                    a[rng.integers(a.size)] = rng.choice([np.nan, np.inf, -np.inf, 0.0, -0.0])
            lanes.append(flat)
        for i in range(single.n_in()):  # shared inputs are the same for both agents
            if single.name_in(i) in shared:
                lanes[1][i] = lanes[0][i]
        scalar = [_call(one, single.name(), lanes[k], [n_x])[0] for k in range(2)]
        pair_in = [
            lanes[0][i]
            if single.name_in(i) in shared
            else np.concatenate([lanes[0][i], lanes[1][i]])
            for i in range(single.n_in())
        ]
        both = _call(two, "paper_agent_pair", pair_in, [2 * n_x])[0]
        finite += int(np.isfinite(both).all())
        assert np.array_equal(both.view(np.uint64), np.concatenate(scalar).view(np.uint64)) or (
            np.array_equal(both, np.concatenate(scalar), equal_nan=True)
        ), f"case {case}"
    assert finite >= 20  # most cases compared real numbers


#: The targets each width is compiled for: the baseline x86-64 (SSE2: every vector split
#: into pairs) and this machine's (``-march=native``: AVX or AVX-512 where it has them).
TARGETS = {"baseline": (), "native": ("-march=native",)}


@pytest.mark.parametrize("target", TARGETS)
@pytest.mark.parametrize("width", [4, 8])
def test_team_lanes_are_bit_identical_to_the_scalar_agent_per_lane(
    tmp_path, vectors, rng, width, target
):
    """The teams' quad and octet (four or eight agents in the lanes of one 32- or 64-byte
    vector): each lane does the scalar agent's operations, every output bit equal to one
    scalar call per lane, on plausible and on extreme inputs, with the measured-state agent
    (its projection's selects); compiled for the baseline target and for this machine's, so
    both widths are checked whatever vector registers the machine has."""
    import casadi as ca

    from codegen import closed_loop, lanes

    group = closed_loop.GROUP_NAMES[width]
    lanes_fn = closed_loop._agent_pair(True, width)
    single = lanes.single_of(f"paper_noisy_agent_{group}")
    cg = ca.CodeGenerator("one.c", {"with_header": False})
    cg.add(single)
    one = _compile_shared(tmp_path, "one", cg.dump(), TARGETS[target])
    cg = ca.CodeGenerator("wide.c", {"with_header": False})
    cg.add(lanes_fn)
    wide = _compile_shared(tmp_path, "wide", lanes.install(cg.dump()), TARGETS[target])
    shared = {"world", "obstacle"}
    n_x = single.sparsity_out(0).nnz()
    finite = 0
    for case in range(20):
        per_lane = []
        for _ in range(width):
            args = random_inputs(single, vectors, rng)
            flat = [
                np.asarray(args[single.name_in(i)], float).ravel(order="F")
                for i in range(single.n_in())
            ]
            if case % 10 == 9:
                for a in flat:
                    a[rng.integers(a.size)] = rng.choice([np.nan, np.inf, -np.inf, 0.0, -0.0])
            per_lane.append(flat)
        for i in range(single.n_in()):
            if single.name_in(i) in shared:
                for k in range(1, width):
                    per_lane[k][i] = per_lane[0][i]
        scalar = np.concatenate(
            [_call(one, single.name(), per_lane[k], [n_x])[0] for k in range(width)]
        )
        wide_in = [
            per_lane[0][i]
            if single.name_in(i) in shared
            else np.concatenate([per_lane[k][i] for k in range(width)])
            for i in range(single.n_in())
        ]
        got = _call(wide, f"paper_noisy_agent_{group}", wide_in, [width * n_x])[0]
        finite += int(np.isfinite(got).all())
        assert np.array_equal(got.view(np.uint64), scalar.view(np.uint64)) or (
            np.array_equal(got, scalar, equal_nan=True)
        ), f"case {case}"
    assert finite >= 14


def test_lane_groups_fill_the_widest_lanes_more_than_half():
    """Each group is one call of a width's Function; every agent in exactly one lane, a
    padded lane repeating its group's last agent; a width is used only more than half full."""
    from codegen.closed_loop import lane_groups

    assert lane_groups(2, 8) == [[0, 1]]
    assert lane_groups(4, 4) == [[0, 1, 2, 3]]
    assert lane_groups(4, 8) == [[0, 1, 2, 3]]
    assert lane_groups(6, 4) == [[0, 1, 2, 3], [4, 5]]
    assert lane_groups(6, 8) == [[0, 1, 2, 3, 4, 5, 5, 5]]
    assert lane_groups(3, 2) == [[0, 1], [2, 2]]
    for widest in (2, 4, 8):
        for n in range(2, 9):
            groups = lane_groups(n, widest)
            assert [a for g in groups for a in dict.fromkeys(g)] == list(range(n))
            for g in groups:
                assert len(g) in (2, 4, 8) and len(g) <= widest
                assert len(set(g)) > len(g) // 2 or len(g) == 2
                assert g[len(set(g)) :] == [g[len(set(g)) - 1]] * (len(g) - len(set(g)))


def test_the_widest_lanes_follow_the_compiler_target(tmp_path):
    """``widest_lanes`` reads the compiler's macros: a compiler that defines __AVX512F__
    gives 8 lanes, __AVX__ 4, neither 2; and what it says names the macro."""
    from codegen.lanes import widest_lanes

    for macros, want in (("__AVX512F__ __AVX__", 8), ("__AVX__", 4), ("__SSE2__", 2)):
        fake = tmp_path / f"cc{want}"
        defines = "".join(f"echo '#define {m} 1'; " for m in macros.split())
        fake.write_text(f"#!/bin/sh\n{defines}\n")
        fake.chmod(0o755)
        lanes, why = widest_lanes(str(fake))
        assert lanes == want, why
        assert (macros.split()[0] in why) == (want > 2)
    lanes, why = widest_lanes("gcc")
    assert lanes in (2, 4, 8) and "gcc" in why


def test_two_lane_rewrite_refuses_an_unknown_statement():
    """A C statement form the rewrite does not know stops code generation (here ``<``)."""
    import casadi as ca

    from codegen import lanes

    x, y = ca.SX.sym("x"), ca.SX.sym("y")
    one = ca.Function("probe_one", [x, y], [ca.if_else(x < y, x * y, x + y)], ["x", "y"], ["z"])
    pair = lanes.pair_function(one, "probe_pair", set())
    cg = ca.CodeGenerator("probe.c", {"with_header": False})
    cg.add(pair)
    with pytest.raises(ValueError, match="unknown C statement"):
        lanes.install(cg.dump())
