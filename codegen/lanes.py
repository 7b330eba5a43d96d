"""Agents in SIMD lanes: the C of one agent's closed loop, rewritten to 2, 4 or 8 lanes.

The aerial manipulators run the same expression graph on different data. CasADi's C
for one agent is a list of single-operation statements (``a7=(a3*a5);``, ``a8=sin(a7);``,
reads of ``arg``, writes of ``res``); here every temporary becomes a vector of doubles
(a GCC vector, ``__attribute__((vector_size(8 * lanes)))``), lane k holding agent k + 1.
``+ - * /``, negation, ``fmin`` and ``fmax`` act on every lane at once (the last two as
selects with libm's rules for NaN and signed zeros, tested against libm); ``sin``,
``sqrt`` and the like are called once per lane, and comparisons give 0 or 1 per lane, as in
the scalar code. Every lane therefore performs exactly the scalar operations, so the result
is bit-identical to evaluating the agent once per lane (docs/performance.md).

``pair_function`` builds the agents' Function as CasADi sees it (each per-agent input and
output gets one column per lane); ``install`` replaces its generated body by the lanes'.
Two lanes (16 bytes, SSE2) carry the paper's two agents; a team's agents go four (32
bytes, AVX) or eight (64 bytes, AVX-512) at a time, the widest the compiler's target has
(``widest_lanes``; ``codegen/closed_loop/agents.py: lane_groups``). GCC's vector extensions
compile at every width on any x86-64, splitting a vector the target lacks, so each width
is tested on every machine. The C-versus-CasADi test of every generated function then
checks the rewrite. A statement form this module does not know stops code generation, so
a CasADi upgrade cannot silently change the arithmetic.
"""

from __future__ import annotations

import os
import re
import subprocess

import casadi as ca

SX = ca.SX

#: Pair Function name -> (one-agent Function, names of inputs the agents share, lanes).
_PAIRS: dict[str, tuple[ca.Function, frozenset[str], int]] = {}

#: Scalar functions of the same files whose sine-cosine pairs share a call.
SINCOS_SCALAR = frozenset({"paper_coupling"})

#: The lane counts, and the prefixes of their vector type and macros (two lanes: the
#: original names).
LANE_COUNTS = (2, 4, 8)
_MACRO = {2: "ACM_V", 4: "ACM_Q", 8: "ACM_O"}
_NAMES = {
    lanes: {
        "v": f"acm_v{lanes}d", "i": f"acm_v{lanes}i", "le": f"{_MACRO[lanes]}_LE",
        "pick": f"{_MACRO[lanes]}_PICK", "fmin": f"{_MACRO[lanes]}_FMIN",
        "fmax": f"{_MACRO[lanes]}_FMAX", "f1": f"{_MACRO[lanes]}1", "f2": f"{_MACRO[lanes]}2",
    }
    for lanes in LANE_COUNTS
}  # fmt: skip


def prelude(lanes: int) -> str:
    """The vector type and macros of ``lanes``-lane arithmetic, as C."""
    n, m = _NAMES[lanes], _MACRO[lanes]
    v, i = n["v"], n["i"]
    one = ", ".join(f"f((x)[{k}])" for k in range(lanes))
    two = ", ".join(f"f((x)[{k}], (y)[{k}])" for k in range(lanes))
    return f"""/* {lanes}-lane arithmetic (one agent a lane), see codegen/lanes.py */
typedef double {v} __attribute__((vector_size({8 * lanes})));
typedef long long {i} __attribute__((vector_size({8 * lanes})));
#define {m}_LE(x, y) __builtin_convertvector(-((x) <= (y)), {v})
#define {m}_PICK(m, x, y) (({v})((({i})(x) & (m)) | (({i})(y) & ~(m))))
/* libm's fmin/fmax: the other argument if one is NaN, the second on a tie (+0, -0) */
#define {m}_FMIN(x, y) {m}_PICK(((x) < (y)) | ((y) != (y)), x, y)
#define {m}_FMAX(x, y) {m}_PICK(((x) > (y)) | ((y) != (y)), x, y)
#define {m}1(f, x) (({v}){{{one}}})
#define {m}2(f, x, y) (({v}){{{two}}})
"""


#: Compiler macros of the vector extensions, widest first, and the lanes each fills.
_TARGETS = (("__AVX512F__", 8), ("__AVX__", 4))


def widest_lanes(cc: str | None = None) -> tuple[int, str]:
    """The widest lane count the C compiler's target holds in one register, and why.

    Asks ``cc`` (``$CC``, default ``gcc``) for its predefined macros with the Makefile's
    ``-march=native`` (without it if the compiler refuses it): ``__AVX512F__`` gives 8 lanes,
    ``__AVX__`` 4, anything else 2. Returns the count and the macro that decided it.
    """
    cc = cc or os.environ.get("CC", "gcc")
    for flags in (["-march=native"], []):
        try:
            out = subprocess.run(
                [cc, *flags, "-dM", "-E", "-x", "c", os.devnull],
                capture_output=True, text=True, timeout=30,
            )  # fmt: skip
        except (OSError, subprocess.TimeoutExpired):
            break
        if out.returncode == 0:
            macros = {line.split()[1] for line in out.stdout.splitlines() if line.count(" ") >= 1}
            for macro, lanes in _TARGETS:
                if macro in macros:
                    return lanes, f"{cc} {' '.join(flags)} defines {macro}".replace("  ", " ")
            return 2, f"{cc} {' '.join(flags)} defines neither __AVX__ nor __AVX512F__"
    return 2, f"{cc} gave no predefined macros"


_A = r"(a\d+)"
_NUM = r"([-+0-9.eE]+|-?inf|nan)"


def _rules(lanes: int) -> list:
    """The statement rewrites for ``lanes`` lanes: (compiled pattern, rewrite)."""
    n = _NAMES[lanes]

    def splat(m):
        return f"{m[1]}=({n['v']}){{{','.join([m[2]] * lanes)}}};"

    rules = [
        (rf"{_A}=\({_A}([*+/-]){_A}\);", lambda m: f"{m[1]}=({m[2]}{m[3]}{m[4]});"),
        (rf"{_A}=\({_A}<={_A}\);", lambda m: f"{m[1]}={n['le']}({m[2]},{m[3]});"),
        (rf"{_A}=\(-{_A}\);", lambda m: f"{m[1]}=(-{m[2]});"),
        (rf"{_A}=casadi_sq\({_A}\);", lambda m: f"{m[1]}=({m[2]}*{m[2]});"),
        (rf"{_A}=casadi_(fmin|fmax)\({_A},{_A}\);",
         lambda m: f"{m[1]}={n[m[2]]}({m[3]},{m[4]});"),
        (rf"{_A}=(sin|cos|tan|sqrt|asin|acos|atan|exp|log|fabs)\({_A}\);",
         lambda m: f"{m[1]}={n['f1']}({m[2]},{m[3]});"),
        # CasADi's own sign function (of reverse-mode derivatives), called once per lane
        (rf"{_A}=casadi_sign\({_A}\);", lambda m: f"{m[1]}={n['f1']}(casadi_sign,{m[2]});"),
        # CasADi's casadi_fabs is libm's fabs in C99 (the library's standard)
        (rf"{_A}=casadi_fabs\({_A}\);", lambda m: f"{m[1]}={n['f1']}(fabs,{m[2]});"),
        (rf"{_A}=atan2\({_A},{_A}\);", lambda m: f"{m[1]}={n['f2']}(atan2,{m[2]},{m[3]});"),
        (rf"{_A}={_NUM};", splat),
    ]  # fmt: skip
    return [(re.compile(rf"^  {p}$"), r) for p, r in rules]


_RULES = {lanes: _rules(lanes) for lanes in _NAMES}
_INPUT = re.compile(rf"^  {_A}=arg\[(\d+)\]\? arg\[\d+\]\[(\d+)\] : 0;$")
_OUTPUT = re.compile(rf"^  if \(res\[(\d+)\]!=0\) res\[\d+\]\[(\d+)\]={_A};$")
_DECL = re.compile(r"^  casadi_real (a\d+(?:, a\d+)*);$")


def pair_function(agent: ca.Function, name: str, shared: set[str], lanes: int = 2) -> ca.Function:
    """The agents' Function: ``agent`` on each column of each input, one column per lane.

    Inputs named in ``shared`` keep their shape and go to both agents; every other input
    and every output gets one column per lane (``lanes``: 2, 4 or 8).
    Registered for ``install``.
    """
    ins, names = [], []
    for i in range(agent.n_in()):
        n, sp = agent.name_in(i), agent.sparsity_in(i)
        if not sp.is_dense() or sp.size2() != 1:
            raise ValueError(f"{agent.name()}: input {n} must be a dense column")
        ins.append(SX.sym(n, sp.size1(), 1 if n in shared else lanes))
        names.append(n)
    cols = [
        agent.call([x if n in shared else x[:, lane] for n, x in zip(names, ins, strict=True)])
        for lane in range(lanes)
    ]
    outs = [ca.horzcat(*[c[j] for c in cols]) for j in range(agent.n_out())]
    pair = ca.Function(name, ins, outs, names, agent.name_out(), {"cse": True})
    _PAIRS[name] = (agent, frozenset(shared), lanes)
    return pair


def single_of(pair_name: str) -> ca.Function:
    """The one-agent Function a registered pair was built from."""
    return _PAIRS[pair_name][0]


def registered(pair_name: str) -> tuple[ca.Function, frozenset[str], int]:
    """A registered pair's one-agent Function, shared inputs and lanes (``pair_function``)."""
    return _PAIRS[pair_name]


def _function_body(source: str, public: str) -> tuple[int, int, str]:
    """Start, end and text of the ``casadi_fK`` block that public function ``public`` calls."""
    call = re.search(
        rf"^CASADI_SYMBOL_EXPORT int {public}\(const casadi_real\*\* arg.*?\)\{{\n"
        rf"  return (casadi_f\d+)\(arg, res, iw, w, mem\);",
        source,
        re.MULTILINE,
    )
    if call is None:
        raise ValueError(f"generated C has no public function {public}")
    head = re.search(rf"^static int {call[1]}\(.*\) \{{\n", source, re.MULTILINE)
    end = source.index("\n}\n", head.end()) + 3
    return head.start(), end, source[head.start() : end]


_TRIG = re.compile(rf"^  {_A}=(sin|cos)\({_A}\);$")
_TARGET = re.compile(rf"^  {_A}=")


def _sincos_pairs(lines: list[str], lanes: int = 2) -> tuple[dict[int, str], int]:
    """Statements to replace so that ``sin(a)`` and ``cos(a)`` of one value share a call.

    CasADi reuses its temporaries, so a pair must read the same temporary with no
    assignment to it in between. The first statement of a pair computes both (glibc's
    ``sincos`` gives the values of ``sin`` and ``cos``, which GCC itself relies on when it
    merges them) into fresh temporaries ``acm_sinK``, ``acm_cosK``; both statements then
    read those. ``lanes``: the lanes of the rewritten code, 1 for scalar CasADi code. Returns the
    replacement statements by line and the number of pairs (temporaries to declare).
    """
    version: dict[str, int] = {}
    seen: dict[tuple[str, int], dict[str, tuple[int, str]]] = {}
    for k, line in enumerate(lines):
        if m := _TRIG.match(line):
            key = (m[3], version.get(m[3], 0))
            seen.setdefault(key, {})[m[2]] = (k, m[1])
        if m := _TARGET.match(line):
            version[m[1]] = version.get(m[1], 0) + 1
    out: dict[int, str] = {}
    pairs = sorted(
        ((key, v) for key, v in seen.items() if len(v) == 2), key=lambda t: t[1]["sin"][0]
    )
    for i, ((arg, _), fn) in enumerate(pairs):
        (k_sin, t_sin), (k_cos, t_cos) = fn["sin"], fn["cos"]
        first, second = sorted([(k_sin, t_sin, "sin"), (k_cos, t_cos, "cos")])
        if lanes >= 2:
            ls = range(lanes)
            decl = ", ".join(f"s{k}, c{k}" for k in ls)
            calls = " ".join(f"__builtin_sincos({arg}[{k}], &s{k}, &c{k});" for k in ls)
            v = _NAMES[lanes]["v"]
            sins, coss = ", ".join(f"s{k}" for k in ls), ", ".join(f"c{k}" for k in ls)
            both = (
                f"{{ double {decl}; {calls} acm_sin{i}=({v}){{{sins}}}; "
                f"acm_cos{i}=({v}){{{coss}}}; }}"
            )
        else:
            both = f"__builtin_sincos({arg}, &acm_sin{i}, &acm_cos{i});"
        out[first[0]] = f"  {both} {first[1]}=acm_{first[2]}{i};"
        out[second[0]] = f"  {second[1]}=acm_{second[2]}{i};"
    return out, len(pairs)


def share_sincos(source: str, public: str) -> str:
    """In the scalar C of public function ``public``, one ``sincos`` per sine-cosine pair.

    GCC merges such pairs itself only where it proves nothing in between can intervene;
    in CasADi's long straight-line functions it often does not (measured).
    """
    start, end, block = _function_body(source, public)
    lines = block.splitlines()
    paired, n_pairs = _sincos_pairs(lines, lanes=1)
    if not paired:
        return source
    decl = max(k for k, ln in enumerate(lines) if ln.startswith("  casadi_real "))
    out = []
    for k, line in enumerate(lines):
        out.append(paired.get(k, line))
        if k == decl:
            out += [f"  casadi_real acm_sin{i}, acm_cos{i};" for i in range(n_pairs)]
    return source[:start] + "\n".join(out) + "\n" + source[end:]


def _lanes_body(agent: ca.Function, shared: frozenset[str], fname: str, lanes: int = 2) -> str:
    """The ``lanes``-lane C of ``agent``'s body, as a function ``fname`` with the pair's layout."""
    cg = ca.CodeGenerator(f"{agent.name()}_one_lane.c", {"with_header": False})
    cg.add(agent)
    _, _, single = _function_body(cg.dump(), agent.name())
    n_in = [agent.sparsity_in(i).nnz() for i in range(agent.n_in())]
    n_out = [agent.sparsity_out(i).nnz() for i in range(agent.n_out())]
    lane_in = [0 if agent.name_in(i) in shared else n_in[i] for i in range(agent.n_in())]
    out = [
        f"static int {fname}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
        "casadi_real* w, int mem) {",
    ]  # strict_c (codegen/__main__.py) adds the (void) casts of the unused arguments
    lines = single.splitlines()[1:]
    paired, n_pairs = _sincos_pairs(lines, lanes)
    vec = _NAMES[lanes]["v"]
    for k, line in enumerate(lines):
        if k in paired:
            out.append(paired[k])
            continue
        if line in ("}", "  return 0;"):
            out.append(line)
            continue
        if m := _DECL.match(line):
            out.append(f"  {vec} {m[1]};")
            if not any(ln.startswith("  casadi_real") for ln in lines[k + 1 :]):
                out += [f"  {vec} acm_sin{i}, acm_cos{i};" for i in range(n_pairs)]
        elif m := _INPUT.match(line):
            i, j = int(m[2]), int(m[3])
            reads = ", ".join(
                f"arg[{i}] ? arg[{i}][{j + lane * lane_in[i]}] : 0" for lane in range(lanes)
            )
            out.append(f"  {m[1]}=({vec}){{{reads}}};")
        elif m := _OUTPUT.match(line):
            i, j = int(m[1]), int(m[2])
            writes = " ".join(
                f"res[{i}][{j + lane * n_out[i]}]={m[3]}[{lane}];" for lane in range(lanes)
            )
            out.append(f"  if (res[{i}]) {{ {writes} }}")
        else:
            for pattern, rewrite in _RULES[lanes]:
                if m := pattern.match(line):
                    out.append(f"  {rewrite(m)}")
                    break
            else:
                raise ValueError(f"lanes: unknown C statement in {agent.name()}: {line!r}")
    return "\n".join(out) + "\n"


def install(source: str) -> str:
    """Replace the body of every registered lanes Function in ``source`` by its lanes' C."""
    present = [name for name in sorted(_PAIRS) if f"int {name}(" in source]
    if not present:
        return source
    for name in sorted(SINCOS_SCALAR):
        if f"int {name}(" in source:
            source = share_sincos(source, name)
    widths = set()
    for name in present:
        agent, shared, lanes = _PAIRS[name]
        widths.add(lanes)
        start, end, block = _function_body(source, name)
        fname = re.match(r"static int (casadi_f\d+)\(", block)[1]
        source = source[:start] + _lanes_body(agent, shared, fname, lanes) + source[end:]
    include = "#include <math.h>\n"
    at = source.index(include) + len(include)
    return source[:at] + "".join(prelude(w) for w in sorted(widths)) + source[at:]
