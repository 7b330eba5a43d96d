"""The controller packages (generated/package/): strict C, no state outside the caller's
structs, the same bits as the runtime in a C software-in-the-loop run, their conventions.

References not written here: the runtime's zero-order-hold loop (its generated period
function, driven from Python), SciPy's rotations for the quaternion helper, and the
compiler and binutils for what the objects hold.
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from runtime.core.library import GENERATED, ROOT
from runtime.deploy import sil
from runtime.deploy.package import Package
from runtime.scenario import load_scenario

PKG = GENERATED / "package" / "paper"
KINDS = ("paper", "load_aware")
STRICT = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
#: What the package may call: libm (and the compiler's own helpers, none on x86-64).
LIBM = {"sin", "cos", "sincos", "atan2", "asin", "sqrt", "sqrtf", "fmax", "fmin", "floor"}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("precision", ["double", "float"])
def test_package_is_strict_c99_without_globals_heap_or_io(tmp_path, kind, precision):
    """Compiles with -std=c99 -Wall -Wextra -Werror -pedantic; no writable data, only libm."""
    flags = STRICT + (["-DACM_FLOAT"] if precision == "float" else [])
    objects = []
    folder = GENERATED / "package" / kind
    for src in (folder / f"acm_{kind}.c", folder / f"acm_{kind}_functions.c"):
        obj = tmp_path / (src.stem + ".o")
        subprocess.run(["gcc", *flags, "-c", str(src), "-o", str(obj)], check=True)
        objects.append(str(obj))
    sizes = subprocess.run(["size", "-A", *objects], capture_output=True, text=True, check=True)
    for line in sizes.stdout.splitlines():
        parts = line.split()
        if parts and parts[0].startswith((".data", ".bss")):
            assert int(parts[1]) == 0, line  # no mutable globals
    undefined = subprocess.run(["nm", "-u", *objects], capture_output=True, text=True, check=True)
    names = {ln.split()[-1] for ln in undefined.stdout.splitlines() if ln.strip().startswith("U")}
    ours = {n for n in names if n.startswith(f"acm_{kind}_")}
    assert names - ours <= LIBM, names - ours - LIBM  # no malloc, printf, ...


def _scenario(overrides=()):
    return load_scenario(sil.DEFAULT_SCENARIO, list(overrides))


@pytest.fixture(scope="module")
def programs():
    sil.build()


# 0.3 mm and 0.3 mrad: at 200 Hz the loop diverges with 1 mm and 1 mrad (at 16 s, measured;
# the runtime's as well as the package's: docs/deploying.md)
NOISE = [
    "agents.common.noise.position_std_m=0.0003",
    "agents.common.noise.angle_std_rad=0.0003",
    "agents.common.noise.joint_std_rad=0.0003",
    "agents.2.noise.seed=7",
]


@pytest.mark.parametrize("overrides", [[], NOISE], ids=["exact", "noisy"])
def test_sil_reproduces_the_runtime_zero_order_hold_run_to_the_bit(lib, programs, overrides):
    """The package in C + the plant's period in C == the runtime's ZOH loop, every state.

    The whole paper scenario (60 s, 12000 periods, the load's mass doubling at 40 s), and
    20 s with seeded measurement noise on every agent.
    """
    sc = _scenario(overrides)
    n_periods = (12000, 4000)[bool(overrides)]
    x_runtime, _ = sil.run_runtime(sc, lib, n_periods)
    run = sil.run_program("double", sc, lib, n_periods)
    assert x_runtime.shape[0] == n_periods + 1  # the runtime's run did not stop early
    assert run.x.shape == x_runtime.shape
    assert np.array_equal(run.x, x_runtime), float(np.max(np.abs(run.x - x_runtime)))


LOAD_AWARE_SIL = ROOT / "scenarios" / "load_aware" / "zoh_200hz_noise.toml"


@pytest.mark.parametrize(
    "overrides",
    [
        ["load_measurement.position_std_m=0.002", "load_measurement.velocity_std_m_s=0.01"],
        ['load_measurement.source="cables"', "load_measurement.delay_s=0.02",
         "load_measurement.direction_std_rad=0.002",
         "load_measurement.direction_rate_std_rad_s=0.02"],
    ],
    ids=["markers", "cables-lagged"],
)  # fmt: skip
def test_load_aware_sil_reproduces_the_runtime_run_to_the_bit(lib, programs, overrides):
    """The load-aware package (references with swing feedback, agents' steps) in C, the
    payload read by the library's sensor model, the swinging plant's period in C == the
    runtime's zero-order-hold loop, every state over 20 s of the tuned configuration at
    200 Hz with 1 mm / 1 mrad noise on the agents and errors on the payload's reading:
    markers, or cable directions through a 20 ms lag."""
    sc = load_scenario(LOAD_AWARE_SIL, overrides)
    assert sc.kind == "swing_load_aware"
    n_periods = 4000
    x_runtime, _ = sil.run_runtime(sc, lib, n_periods)
    run = sil.run_program("double", sc, lib, n_periods)
    assert x_runtime.shape[0] == n_periods + 1
    blocks = lib.manifest["state"]["blocks"]["swing_load_aware"]
    f0, f1 = blocks["reference_filter"]
    assert np.abs(x_runtime[-1, f0:f1]).max() > 1e-4  # the feedback's filter did move
    assert np.array_equal(run.x, x_runtime), float(np.max(np.abs(run.x - x_runtime)))


def test_float_build_stays_within_a_millimetre_of_double(lib, programs):
    """The single-precision package over the paper run: load within 1 mm of the double run's.

    Measured: 0.12 mm at most over 60 s (2026-12-17); the bound is a regression guard.
    """
    out = sil.compare(_scenario(), lib)
    assert out["identical_double"]
    assert 0 < out["float_max_load_position_difference_m"] < 1e-3
    assert out["load_error_max_m"]["float"] < out["load_error_max_m"]["double"] + 1e-3


def test_yaw_readings_that_jump_by_two_pi_change_nothing(lib, programs):
    """Yaw readings off by -2 pi, 0, +2 pi in turn: the unwrapped loop is the plain one.

    Unwrapping adds and removes 2 pi, a rounding of 1e-15 rad; over 20 s the states stay
    within 1e-9 of the plain run (measured 0.0 to 1e-12). Without unwrapping the yaw error
    jumps by 2 pi every period and the run falls apart.
    """
    sc, n_periods = _scenario(), 4000
    plain = sil.run_program("double", sc, lib, n_periods)
    jumps = sil.run_program("double", sc, lib, n_periods, yaw_jumps=True)
    assert np.all(np.isfinite(jumps.x))
    assert np.max(np.abs(jumps.x - plain.x)) < 1e-9


# ---- the API through ctypes -------------------------------------------------------------


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    """The package compiled as a shared object and bound through ctypes."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not found")
    return Package(build_dir=tmp_path_factory.mktemp("package"))


def test_init_starts_the_references_at_the_measurement_and_the_filter_at_its_attitude(api, rng):
    q, q_dot = rng.normal(size=9), rng.normal(size=9)
    est = rng.normal(size=17)
    s = api.init(api.measurement(q, q_dot), est)
    x = np.array(s.x)
    np.testing.assert_array_equal(x[:7], q[[0, 1, 2, 5, 6, 7, 8]])
    np.testing.assert_array_equal(x[7:11], [q[3], 0.0, q[4], 0.0])
    np.testing.assert_array_equal(x[11:], est)
    assert s.yaw == q[5]


def test_step_refuses_a_bad_period_and_a_non_finite_measurement_untouched(lib, api, vectors):
    p = api.params(
        vectors["arm"], vectors["agents"]["ctrl"][:, 1], vectors["obstacle"], vectors["world"]
    )
    m = api.measurement([0.1, -0.2, 1.3, 0.01, -0.02, 0.3, 0.1, 0.6, -1.0], np.zeros(9))
    r = api.Reference()
    r.p[:] = [0.2, -0.1, 0.5]
    s = api.init(m, np.ones(17))
    before = np.array(s.x)
    for dt in (0.0, -0.005, float("nan")):
        assert api.step(s, p, m, r, dt)[0] == 1
    np.testing.assert_array_equal(np.array(s.x), before)
    m.q_dot[4] = float("nan")
    assert api.step(s, p, m, r, 0.005)[0] == 2
    np.testing.assert_array_equal(np.array(s.x), before)
    m.q_dot[4] = 0.0
    code, u = api.step(s, p, m, r, 0.005)
    assert code == 0
    # the step advanced the state by dt times the rate the library's controller gives
    ref = lib.function("agent_controller")(
        q=np.array(m.q), q_dot=np.array(m.q_dot), xc=before, p_d=np.array(r.p),
        v_d=np.zeros(3), a_d=np.zeros(3), arm_nominal=vectors["arm"],
        ctrl=vectors["agents"]["ctrl"][:, 1], obstacle=vectors["obstacle"],
        world=vectors["world"],
    )  # fmt: skip
    np.testing.assert_array_equal(np.array(s.x), before + 0.005 * ref["xc_dot"])
    assert u.thrust == ref["thrust"]
    np.testing.assert_array_equal(np.array(u.torque), ref["torque"])
    np.testing.assert_array_equal(np.array(u.joint_torque), ref["joint_torque"])


def test_quaternion_and_body_rates_give_the_euler_coordinates(api, rng):
    """Against SciPy's ZYX angles, and body rates from a central difference of R(t).

    The quaternion is scaled by 1.7 or negated (the same rotation); yaw near +-pi too.
    Tolerances: angles 1e-12 rad, rates 1e-7 rad/s (the difference's error at h = 1e-6).
    """
    for k in range(20):
        euler = rng.uniform([-1.2, -1.3, -np.pi], [1.2, 1.3, np.pi])
        if k == 0:
            euler[2] = np.pi - 1e-9
        rates = rng.normal(size=3)
        rot = Rotation.from_euler("ZYX", euler[::-1])
        h = 1e-6
        r_plus = Rotation.from_euler("ZYX", (euler + h * rates)[::-1]).as_matrix()
        r_minus = Rotation.from_euler("ZYX", (euler - h * rates)[::-1]).as_matrix()
        omega_hat = rot.as_matrix().T @ (r_plus - r_minus) / (2 * h)
        omega_body = np.array([omega_hat[2, 1], omega_hat[0, 2], omega_hat[1, 0]])
        x, y, z, w = rot.as_quat()
        quat = np.array([w, x, y, z]) * (1.7 if k % 2 else -1.0)
        pos, vel, eta, eta_dot = (rng.normal(size=3) for _ in range(4))
        m = api.measurement_from_quaternion(pos, vel, quat, omega_body, eta, eta_dot)
        q, q_dot = np.array(m.q), np.array(m.q_dot)
        np.testing.assert_array_equal(q[[0, 1, 2, 6, 7, 8]], np.r_[pos, eta])
        np.testing.assert_array_equal(q_dot[[0, 1, 2, 6, 7, 8]], np.r_[vel, eta_dot])
        wrapped = (q[3:6] - euler + np.pi) % (2 * np.pi) - np.pi
        np.testing.assert_allclose(wrapped, 0, atol=1e-12)
        np.testing.assert_allclose(q_dot[3:6], rates, atol=1e-7)


def test_reference_generator_is_the_librarys_6(lib, api, vectors, rng):
    load_ref = rng.normal(size=20) * 0.3 + np.r_[0, 0, 1, 0, 0, np.zeros(15)]
    refs = api.references(load_ref, vectors["load"])
    want = lib.function("ee_desired_trajectory")(load_ref=load_ref, load=vectors["load"])
    for i in range(2):
        for k in "pva":
            np.testing.assert_array_equal(np.array(getattr(refs[i], k)), want[f"{k}_{i + 1}"])


@pytest.mark.parametrize("kind", KINDS)
def test_package_manifest_matches_the_header(kind):
    """Sizes in package.json are the header's #defines (what a user compiles against)."""
    folder = GENERATED / "package" / kind
    info = json.loads((folder / "package.json").read_text())
    header = (folder / f"acm_{kind}.h").read_text()
    upper = f"ACM_{kind.upper()}"
    for name, value in info["sizes"].items():
        assert f"#define {upper}_{name} {value}\n" in header
    assert f'#define {upper}_SOURCE_HASH "{info["source_hash"]}"' in header
    assert (
        info["source_hash"] == json.loads((GENERATED / "manifest.json").read_text())["source_hash"]
    )
    assert (folder / f"acm_{kind}.c").exists()


# ---- the load-aware package's reference generator and load measurement -------------------


@pytest.fixture(scope="module")
def load_aware_api(tmp_path_factory):
    return Package("load_aware", build_dir=tmp_path_factory.mktemp("load_aware"))


def _bar_state(rng):
    """A swinging bar's state [p, v, quaternion w x y z, body rates] and its attachment
    points' positions and velocities (3, 2), from SciPy's rotation."""
    p, v = rng.normal(size=3) * 0.3 + [0.1, 0.2, 1.0], rng.normal(size=3) * 0.4
    rot = Rotation.from_rotvec(rng.normal(size=3) * 0.2)
    omega_b = rng.normal(size=3)
    x, y, z, w = rot.as_quat()
    attach_body = np.array([[-1.0, 0, 0], [1.0, 0, 0]])  # the nominal bar of length 2 m
    r = rot.apply(attach_body)
    omega = rot.apply(omega_b)
    pos = (p + r).T
    vel = (v + np.cross(omega, r)).T
    return np.r_[p, v, w, x, y, z, omega_b], pos, vel


def test_load_aware_references_are_the_closed_loops(lib, load_aware_api, rng):
    """The package's generator and the library's measured route
    (``load_aware_measured_references``) against the closed loop's own references (the generated
    ``swing_load_aware_coupling`` that the runtime runs, on a state with two agents, a
    swinging bar and a correction filter off zero): tilt-aware, the swing feedback on, its
    swing rate against the measured end-effectors and part of it on the collocated path.
    p, v, a and the collocated path's part within 1e-12, and the filter advanced by dt
    times the coupling's rate."""
    api = load_aware_api
    sc = load_scenario(
        "scenarios/load_aware/paper.toml",
        ["load_aware.tilt_feedforward=true", "load_aware.feedback_swing_rate_per_s=2.5",
         "load_aware.feedback_velocity_per_s=0.8", "load_aware.feedback_position_per_s2=0.6",
         "load_aware.swing_arm_share=1.0", "load_aware.correction_arm_share=0.5",
         "load_aware.swing_rate_measured_top=true",
         "agents.2.controller.rest_eta_rad=[0.1, -0.5, -0.4]"],
    )  # fmt: skip
    p = sc.param_arrays(lib.parameter_fields)
    coupling = lib.function("swing_load_aware_coupling")
    n_agent = len(lib.manifest["state"]["agent"])
    blocks = lib.manifest["state"]["blocks"]["swing_load_aware"]
    x = np.zeros(blocks["measurement_lag"][1])
    agents = []
    for i in range(2):
        q = np.r_[rng.normal(size=3) * 0.3 + [0, 0, 2], rng.uniform(-0.1, 0.1, 3),
                  0.1, -0.6, -0.3] + rng.normal(scale=0.02, size=9)  # fmt: skip
        q_dot = rng.normal(scale=0.2, size=9)
        x[n_agent * i : n_agent * i + 18] = np.r_[q, q_dot]
        agents.append(api.measurement(q, q_dot))
    x_payload, pos, vel = _bar_state(rng)
    lo, hi = blocks["payload"]
    x[lo:hi] = x_payload
    filt = rng.normal(size=24) * 0.01
    x[blocks["reference_filter"][0] : blocks["reference_filter"][1]] = filt
    load_ref = rng.normal(size=30) * 0.2 + np.r_[0, 0, 1, 0, 0, np.zeros(25)]
    inputs = {"x": x, "load_ref": load_ref, "agent_noise": np.zeros((9, 2), order="F"),
              "cable_noise": np.zeros((6, 2), order="F")}  # fmt: skip
    inputs.update({k.name: p[k.name] for k in coupling.inputs if k.name not in inputs})
    want = coupling(**inputs)
    params = [api.params(p["arm_nominal"][:, i], p["ctrl"][:, i], p["obstacle"], p["world"])
              for i in range(2)]  # fmt: skip
    state = api.reference_state()
    np.testing.assert_array_equal(np.array(state.filter), 0.0)
    state.filter[:] = filt
    measured = api.LoadMeasurement()
    measured.position[:], measured.velocity[:] = pos.T.reshape(-1), vel.T.reshape(-1)
    code, refs = api.load_aware_references(
        state, params, p["load_aware"], p["world"], load_ref, measured, agents, 0.004
    )
    assert code == 0
    for i in range(2):
        for k in ("p", "v", "a", "arm_v", "arm_a"):
            np.testing.assert_allclose(getattr(refs[i], k), want[f"{k}_d"][:, i], atol=1e-12)
    assert np.abs(want["arm_v_d"]).max() > 1e-6  # the collocated path does carry a part
    np.testing.assert_allclose(
        np.array(state.filter), filt + 0.004 * want["filter_rate"][:24], atol=1e-14
    )
    # the library's route takes the same measurement (attachment points, each agent's q)
    route = lib.function("load_aware_measured_references")(
        load_ref=load_ref, attach_position=pos, attach_velocity=vel, filter=filt,
        load_aware=p["load_aware"], world=p["world"],
        q=np.column_stack([x[n_agent * i : n_agent * i + 9] for i in range(2)]),
        q_dot=np.column_stack([x[n_agent * i + 9 : n_agent * i + 18] for i in range(2)]),
        arm_nominal=p["arm_nominal"], ctrl=p["ctrl"],
    )  # fmt: skip
    for k in ("p", "v", "a", "arm_v", "arm_a"):
        np.testing.assert_allclose(route[k], want[f"{k}_d"], atol=1e-12)
    np.testing.assert_allclose(route["filter_rate"], want["filter_rate"][:24], atol=1e-12)


def test_load_from_cables_puts_each_point_a_stretched_cable_below_its_end_effector(
    lib, load_aware_api, vectors, rng
):
    """Against the measurement model written out here: the length under a static half of
    the nominal weight along the normalised direction; the rate scaled by that length."""
    api = load_aware_api
    fields = lib.parameter_fields("load_aware")
    la = dict(zip(fields, vectors["load_aware"], strict=True))
    g = vectors["world"][0]
    ee, ee_dot = rng.normal(size=(3, 2)), rng.normal(size=(3, 2))
    direction = rng.normal(size=(3, 2)) * 2.0  # not unit: the package normalises
    rate = rng.normal(size=(3, 2))
    m = api.load_from_cables(vectors["load_aware"], vectors["world"], ee, ee_dot, direction, rate)
    for i in range(2):
        length = la[f"cable_length_{i + 1}"] + la["mass"] * g / 2 / la[f"stiffness_{i + 1}"]
        unit = direction[:, i] / np.linalg.norm(direction[:, i])
        np.testing.assert_allclose(
            m.position[3 * i : 3 * i + 3], ee[:, i] + length * unit, atol=1e-14
        )
        np.testing.assert_allclose(
            m.velocity[3 * i : 3 * i + 3], ee_dot[:, i] + length * rate[:, i], atol=1e-14
        )
    route = lib.function("load_aware_measured_load_from_cables")(
        ee_position=ee,
        ee_velocity=ee_dot,
        direction=direction,
        direction_rate=rate,
        load_aware=vectors["load_aware"],
        world=vectors["world"],
    )  # fmt: skip  (the library's route: the same numbers)
    np.testing.assert_allclose(np.ravel(route["position"], "F"), m.position, atol=1e-14)
    np.testing.assert_allclose(np.ravel(route["velocity"], "F"), m.velocity, atol=1e-14)


def test_end_effector_is_the_librarys_kinematics(lib, load_aware_api, vectors, rng):
    """Position against ``ee_kinematics``, velocity against its Jacobian times q_dot."""
    api = load_aware_api
    p = api.params(vectors["arm"], vectors["ctrl"], vectors["obstacle"], vectors["world"])
    q, q_dot = rng.normal(size=9), rng.normal(size=9)
    pos, vel = api.end_effector(p, api.measurement(q, q_dot))
    want = lib.function("ee_kinematics")(q=q, arm=vectors["arm"])
    np.testing.assert_allclose(pos, want["ee"], atol=1e-14)
    np.testing.assert_allclose(vel, want["J"] @ q_dot, atol=1e-13)
    route = lib.function("load_aware_measured_end_effector")(
        q=q, q_dot=q_dot, arm_nominal=vectors["arm"]
    )
    np.testing.assert_allclose(np.ravel(route["position"]), pos, atol=1e-14)
    np.testing.assert_allclose(np.ravel(route["velocity"]), vel, atol=1e-14)


@pytest.mark.parametrize(
    "scenario", ["scenarios/paper.toml", "scenarios/load_aware/feedback_cables.toml"]
)
def test_scenario_parameters_in_c_are_the_runtimes(lib, tmp_path, scenario):
    """``python -m runtime.package`` writes C that compiles with the package (strict flags)
    and holds the runtime's packed values exactly (read back through ctypes)."""
    import ctypes

    from runtime.core.library import ROOT
    from runtime.deploy.package import c_parameters

    sc = load_scenario(ROOT / scenario)
    kind = sc.controller
    api = Package(kind, build_dir=tmp_path)
    src = tmp_path / "params.c"
    src.write_text(c_parameters(sc, lib))
    folder = GENERATED / "package" / kind
    so = tmp_path / "libparams.so"
    subprocess.run(
        ["gcc", *STRICT, "-fPIC", "-shared", f"-I{folder}", str(src), "-o", str(so)], check=True
    )
    dll = ctypes.CDLL(str(so))
    pre = f"acm_{kind}"
    params = (api.Params * 2).in_dll(dll, f"{pre}_scenario_params")
    p = sc.param_arrays(lib.parameter_fields)
    for i in range(2):
        for name in ("arm_nominal", "ctrl", "obstacle", "world"):
            want = np.asarray(p[name], float)
            want = want[:, i] if want.ndim == 2 else want.reshape(-1)
            np.testing.assert_array_equal(np.array(getattr(params[i], name)), want)
    est = (ctypes.c_double * (2 * 17)).in_dll(dll, f"{pre}_scenario_estimates")
    want = np.concatenate([a.initial.estimates() for a in sc.agents])
    np.testing.assert_array_equal(np.array(est), want)
    ref = "load" if kind == "paper" else "load_aware"
    vec = np.asarray(p[ref], float).reshape(-1)
    got = (ctypes.c_double * vec.size).in_dll(dll, f"{pre}_scenario_{ref}")
    np.testing.assert_array_equal(np.array(got), vec)


def test_the_templates_calls_are_rendered_from_the_functions_description():
    """``@CALL``: each port bound by name lands at the function's own position; a port
    without a binding, or a binding of a port the function lacks, is refused; ``name?=``
    binds only a port the function has. ``@DECLARE`` sizes the pointer arrays."""
    from codegen.package import render_calls

    functions = {"acm_x_f": {"inputs": [["b", 3], ["a", 1]], "outputs": [["y", 2]]}}
    text = "  @DECLARE f@\n  @CALL f a=A y=Y b=B extra?=E@"
    out = render_calls(text, "acm_x", functions)
    assert out == (
        "  const acm_real *arg[2];\n  acm_real *res[1];\n"
        "  arg[0] = B;\n  arg[1] = A;\n  res[0] = Y;\n  @P@_f(arg, res, 0, 0, 0);"
    )
    with pytest.raises(ValueError, match=r"unbound ports \['b'\]"):
        render_calls("@CALL f a=A y=Y@", "acm_x", functions)
    with pytest.raises(ValueError, match=r"unknown ports \['c'\]"):
        render_calls("@CALL f a=A b=B y=Y c=C@", "acm_x", functions)


def test_every_template_call_names_a_packaged_function():
    """No hand-written ``arg[]``/``res[]`` block is left in the templates: each call of a
    generated function is a ``@CALL`` marker."""
    for path in sorted((ROOT / "codegen" / "templates").glob("*.c")):
        text = path.read_text()
        assert "arg[0]" not in text and "res[0]" not in text, path.name
        assert text.count("@CALL ") == text.count("@DECLARE "), path.name
