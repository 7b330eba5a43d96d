"""The controllers as self-contained C packages for a flight computer or another simulator.

``make codegen`` writes ``generated/package/paper/`` and ``generated/package/load_aware/``:
the CasADi C of one agent's controller (the same ``symbolic/controller.py`` expression the
closed loop runs), of the reference generator (the paper's (6), or the load-aware
references with swing feedback and the load measured from the cables) and of the
quaternion helper (``symbolic/measurement.py``); the API around them
(``codegen/templates/package.c``: init and a fixed-rate step that advances the controller
state by forward Euler, as the zero-order-hold loop does); and a header with every size and
parameter index as a ``#define`` (``codegen/templates/package.h``). No heap, no
globals (CasADi's read-only sparsity tables only), reentrant; ``-DACM_FLOAT`` builds it in
single precision. ``package.json`` records the source hash and the sizes.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import casadi as ca

from codegen import controller
from codegen.model import make
from codegen.params import ARM, BAR_CABLES, CTRL, LOAD, LOAD_AWARE, OBSTACLE, WORLD, ParamVector
from codegen.sources import strict_c
from codegen.unpack import (
    arm_model,
    feedback_gains,
    gravity,
    load_params,
    measurement_model,
    nominal_payload,
    tilt_model,
)
from symbolic import aerial_manipulator as am
from symbolic import closed_loop as cl
from symbolic import load_aware as la
from symbolic import load_measurement as lm
from symbolic import measurement, nsb
from symbolic.controller import (
    ESTIMATE_NAMES,
    FILTER_NAMES,
    REFERENCE_NAMES,
    STATE_NAMES,
)
from symbolic.layout import COORDINATES

SX = ca.SX
TEMPLATES = Path(__file__).resolve().parent / "templates"
_REAL = "#ifndef casadi_real\n#define casadi_real double\n#endif\n"
# the generated code's scalar type follows the package's (-DACM_FLOAT: float)
_REAL_SWITCH = (
    "#ifndef casadi_real\n#ifdef ACM_FLOAT\n#define casadi_real float\n#else\n"
    "#define casadi_real double\n#endif\n#endif\n"
)


def agent_functions(prefix: str, load_aware: bool = False) -> list[ca.Function]:
    """One agent's controller, its initial state and the quaternion helper (every package).

    ``load_aware``: the load-aware agent (``controller.Extensions``; its references carry
    the part the joints and the vehicle's height realise alone).
    """
    agent = controller.agent_function(f"{prefix}_agent_fn", controller.COMMANDS, load_aware)
    q = SX.sym("q", 9)

    # the controller state at rest: NSB references at the measured coordinates, the command
    # filter at the measured roll and pitch (at rest, the raw command's), estimates as given
    estimates = SX.sym("estimates", len(ESTIMATE_NAMES))
    assert FILTER_NAMES == ("phi_f", "phi_f_dot", "theta_f", "theta_f_dot")
    roll, pitch = (q[COORDINATES.index("euler", k)] for k in (0, 1))
    x0 = ca.vertcat(q[am.CONTROLLED], roll, 0, pitch, 0, estimates)
    initial = make(f"{prefix}_initial_state_fn", {"q": q, "estimates": estimates}, {"xc": x0})
    return [agent, initial, coordinates_function(prefix)]


def paper_reference_functions(prefix: str) -> list[ca.Function]:
    """The paper's reference generator (6): end-effector references from the load's."""
    p_load, load_ref = LOAD.symbol(), SX.sym("load_ref", cl.N_REF)
    refs = cl.paper_references(load_ref, load_params(p_load))
    return [
        make(
            f"{prefix}_references_fn",
            {"load_ref": load_ref, "load": p_load},
            {k: ca.horzcat(*[r[k] for r in refs]) for k in ("p", "v", "a")},
        )
    ]


def load_aware_reference_functions(prefix: str, suffix: str = "_fn") -> list[ca.Function]:
    """The load-aware references with swing feedback, and the load measured from cables.

    Named ``<prefix>_references<suffix>``, ``<prefix>_load_from_cables<suffix>``,
    ``<prefix>_end_effector<suffix>`` (the library has them too, without the suffix).

    As the closed loop's (``codegen.closed_loop.Plant.refs``): the payload's position and
    velocity are the attachment points' mean, each cable's swing rate its attachment
    point's velocity; the correction filter's rate is returned for the caller to integrate.
    """
    n = BAR_CABLES
    vec, p_world = LOAD_AWARE.symbol(), WORLD.symbol()
    g = gravity(p_world)
    model = nominal_payload(vec)
    load_ref = SX.sym("load_ref", la.N_REF)
    pos, vel = SX.sym("attach_position", 3, n), SX.sym("attach_velocity", 3, n)
    filt = SX.sym("filter", la.FILTER_STATES_PER_CABLE * n)
    # each agent's measurement and parameters: the tilt-aware references' vehicles and the
    # swing feedback's measured end-effectors (the closed loop's Plant.refs)
    q, q_dot = SX.sym("q", 9, n), SX.sym("q_dot", 9, n)
    p_arm, p_ctrl = SX.sym("arm_nominal", ARM.size, n), SX.sym("ctrl", CTRL.size, n)
    tilt = tilt_model(vec, p_arm, p_ctrl)
    top = ca.horzcat(*[
        nsb.level_ee_velocity(q[am.CONTROLLED, i], q_dot[am.CONTROLLED, i],
                              arm_model(p_arm[:, i]))
        for i in range(n)
    ])  # fmt: skip
    p_payload, v_payload = lm.payload_motion(pos, vel)
    lead = LOAD_AWARE.get(vec, "cable_lead")
    refs, rate = la.feedback_references(
        load_ref, model, g, p_payload, v_payload, filt, feedback_gains(vec), vel, tilt, top, lead
    )
    references = make(
        f"{prefix}_references{suffix}",
        {"load_ref": load_ref, "attach_position": pos, "attach_velocity": vel, "filter": filt,
         "load_aware": vec, "world": p_world, "q": q, "q_dot": q_dot, "arm_nominal": p_arm,
         "ctrl": p_ctrl},
        {**{k: ca.horzcat(*[r[k] for r in refs]) for k in ("p", "v", "a", "arm_v", "arm_a")},
         "filter_rate": rate},
    )  # fmt: skip
    ee, ee_dot = SX.sym("ee_position", 3, n), SX.sym("ee_velocity", 3, n)
    d, d_dot = SX.sym("direction", 3, n), SX.sym("direction_rate", 3, n)
    length = measurement_model(vec, g).cable_length
    cables = [
        lm.from_cable(ee[:, i], ee_dot[:, i], d[:, i] / ca.norm_2(d[:, i]), d_dot[:, i], length[i])
        for i in range(n)
    ]
    from_cables = make(
        f"{prefix}_load_from_cables{suffix}",
        {"ee_position": ee, "ee_velocity": ee_dot, "direction": d, "direction_rate": d_dot,
         "load_aware": vec, "world": p_world},
        {"position": ca.horzcat(*[c[0] for c in cables]),
         "velocity": ca.horzcat(*[c[1] for c in cables])},
    )  # fmt: skip
    q, q_dot, p_arm = SX.sym("q", 9), SX.sym("q_dot", 9), ARM.symbol("arm_nominal")
    e = am.ee_position(q, arm_model(p_arm))
    end_effector = make(
        f"{prefix}_end_effector{suffix}",
        {"q": q, "q_dot": q_dot, "arm_nominal": p_arm},
        {"position": e, "velocity": ca.jtimes(e, q, q_dot)},
    )
    return [references, from_cables, end_effector]


def coordinates_function(prefix: str) -> ca.Function:
    """Quaternion and body rates -> the controller's ``q``, ``q_dot`` (``symbolic/measurement``)."""
    ins = {
        "position": SX.sym("position", 3),
        "velocity": SX.sym("velocity", 3),
        "quat": SX.sym("quat", 4),
        "omega_body": SX.sym("omega_body", 3),
        "joints": SX.sym("joints", 3),
        "joint_rates": SX.sym("joint_rates", 3),
    }
    q, q_dot = measurement.coordinates(*ins.values())
    return make(f"{prefix}_coordinates_fn", ins, {"q": q, "q_dot": q_dot})


def _index_defines(upper: str, vec: ParamVector, tag: str) -> list[str]:
    out = [f"#define {upper}_N_{tag} {vec.size} /* {vec.doc} */"]
    for i, f in enumerate(vec.fields):
        name = re.sub(r"[^A-Za-z0-9]", "_", f.name).upper()
        out.append(f"#define {upper}_{tag}_{name} {i} /* [{f.unit}] {f.doc} */")
    return out


def _size_of(f: ca.Function, name: str, out: bool = False) -> int:
    sp = f.sparsity_out(name) if out else f.sparsity_in(name)
    return int(sp.numel())


#: The load-aware references' part for the collocated path (the reference struct's).
REFERENCE_MORE = (
    "    acm_real arm_v[3]; /* the part of v the joints and the vehicle's height realise */\n"
    "    acm_real arm_a[3]; /* its rate */\n"
)

#: The packages: title, reference generator, the parameter vectors of their #defines.
KINDS = {
    "paper": (
        "the paper's controller, references from (6)",
        paper_reference_functions,
        "references_paper",
        ((LOAD, "LOAD"),),
    ),
    "load_aware": (
        "the load-aware controller: tilt-aware references with swing feedback, the load-aware "
        "agent",
        load_aware_reference_functions,
        "references_load_aware",
        ((LOAD_AWARE, "LOAD_AWARE"),),
    ),
}


def write_package(kind: str, out_dir: Path, header: str, digest: str) -> dict:
    """Write the package ``kind`` (``KINDS``) into ``out_dir``; return its description."""
    title, reference_functions, fragment, vectors = KINDS[kind]
    prefix = f"acm_{kind}"
    upper = prefix.upper()
    funcs = agent_functions(prefix, kind == "load_aware") + reference_functions(prefix)
    agent, references = funcs[0], funcs[3]
    cg = ca.CodeGenerator(f"{prefix}_functions.c", {"with_header": False, "verbose": False})
    for f in funcs:
        cg.add(f)
    source = cg.dump()
    assert _REAL in source
    source = strict_c(source.replace(_REAL, _REAL_SWITCH))
    sizes, defines = _defines(kind, upper, agent, references, vectors, digest)
    info = _description(kind, prefix, digest, sizes, funcs)
    subs = {
        "@HEADER@": header.strip(),
        "@TITLE@": title,
        "@REFERENCE_MORE@": REFERENCE_MORE if kind == "load_aware" else "",
        "@DEFINES@": "\n".join(defines),
        "@REFERENCES_H@": (TEMPLATES / f"{fragment}.h").read_text().strip(),
        "@REFERENCES_C@": (TEMPLATES / f"{fragment}.c").read_text().strip(),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    for template, name in (("package.h", f"{prefix}.h"), ("package.c", f"{prefix}.c")):
        text = (TEMPLATES / template).read_text()
        for k, v in subs.items():
            text = text.replace(k, v)
        text = render_calls(text, prefix, info["functions"])
        # the prefix last: the fragments use it too
        text = text.replace("@PU@", upper).replace("@P@", prefix)
        _write(out_dir / name, text)
    _write(out_dir / f"{prefix}_functions.c", header + source)
    _write(out_dir / "package.json", json.dumps(info, indent=1) + "\n")
    return info


_MARKER = re.compile(r"^( *)@(DECLARE|CALL) (\w+)((?: [\w?]+=\S+)*)@$", re.M)


def render_calls(text: str, prefix: str, functions: dict) -> str:
    """The templates' calls of the generated functions, rendered from their description.

    ``@DECLARE name@``: the ``arg``/``res`` pointer arrays of ``<prefix>_name``, sized by
    its inputs and outputs. ``@CALL name in=expr ... out=expr ...@``: each input's and
    output's pointer, bound by name and placed at the function's own position, then the
    call. Every input and output needs a binding; a binding ``name?=expr`` is used only
    when the function has that port (the load-aware agent's arm references); any other
    binding the function does not have is an error.
    """

    def one(m: re.Match) -> str:
        indent, what, short, bound = m.group(1), m.group(2), m.group(3), m.group(4).split()
        fn = functions[f"{prefix}_{short}"]
        ins, outs = [p[0] for p in fn["inputs"]], [p[0] for p in fn["outputs"]]
        if what == "DECLARE":
            return f"{indent}const acm_real *arg[{len(ins)}];\n{indent}acm_real *res[{len(outs)}];"
        binding, optional = {}, set()
        for b in bound:
            port, expr = b.split("=", 1)
            if port.endswith("?"):
                port = port[:-1]
                optional.add(port)
            binding[port] = expr
        missing = [p for p in ins + outs if p not in binding]
        unknown = [p for p in binding if p not in ins + outs and p not in optional]
        if missing or unknown:
            raise ValueError(f"@CALL {short}: unbound ports {missing}, unknown ports {unknown}")
        lines = [f"arg[{i}] = {binding[p]};" for i, p in enumerate(ins)]
        lines += [f"res[{i}] = {binding[p]};" for i, p in enumerate(outs)]
        lines.append(f"@P@_{short}(arg, res, 0, 0, 0);")
        return "\n".join(indent + line for line in lines)

    return _MARKER.sub(one, text)


def _defines(kind, upper, agent, references, vectors, digest) -> tuple[dict, list[str]]:
    """The package's sizes and its header's ``#define`` lines (sizes, indices, hash)."""
    sizes = {
        "N_AGENTS": BAR_CABLES,
        "N_Q": _size_of(agent, "q"),
        "N_STATE": _size_of(agent, "xc"),
        "N_ESTIMATES": len(ESTIMATE_NAMES),
        "N_LOAD_REF": _size_of(references, "load_ref"),
    }
    if kind == "load_aware":
        sizes["N_FILTER"] = _size_of(references, "filter")
    defines = [f"#define {upper}_{k} {v}" for k, v in sizes.items()]
    # the yaw's index in q = [x, y, z, phi, theta, psi, eta1, eta2, eta3]
    q_psi = am.CONTROLLED[REFERENCE_NAMES.index("psi_d")]
    defines.append(f"#define {upper}_Q_PSI {q_psi} /* the yaw's index in q */")
    defines.append(f'#define {upper}_SOURCE_HASH "{digest}"')
    for vec, tag in ((ARM, "ARM_NOMINAL"), (CTRL, "CTRL"), (OBSTACLE, "OBSTACLE"),
                     (WORLD, "WORLD"), *vectors):  # fmt: skip
        defines += _index_defines(upper, vec, tag)
    for i, name in enumerate(STATE_NAMES):
        defines.append(f"#define {upper}_STATE_{name.upper()} {i}")
    return sizes, defines


def _description(kind: str, prefix: str, digest: str, sizes: dict, funcs) -> dict:
    """``package.json``: the files, sizes, names and every function's inputs and outputs."""
    return {
        "generated_by": "make codegen",
        "source_hash": digest,
        "kind": kind,
        "prefix": prefix,
        "files": [f"{prefix}.h", f"{prefix}.c", f"{prefix}_functions.c"],
        "sizes": sizes,
        "state": list(STATE_NAMES),
        "references": list(REFERENCE_NAMES),
        "functions": {
            f.name(): {
                "inputs": [[f.name_in(i), _size_of(f, f.name_in(i))] for i in range(f.n_in())],
                "outputs": [
                    [f.name_out(i), _size_of(f, f.name_out(i), True)] for i in range(f.n_out())
                ],
            }
            for f in funcs
        },
    }


def _write(path: Path, text: str) -> None:
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
