"""C of the chunk functions: ``k`` calls of a generated RK4 step in a loop.

Also the gradient's chunks (``grad_forward_c``, ``grad_reverse_c``, ``grad_tangent_c``):
the same loop over a step that also gives the cost terms at its start, the loop backwards
over its reverse, and the loop over its tangent step (forward sensitivities).

The chunk is defined in ``closed_loop._chunk`` as a CasADi ``mapaccum``, whose generated C
copies every fixed input (the parameter vectors) ``k`` times per call and copies the states
up through its nested blocks: about 40 % of a chunk's time (measured). This writes the same
function as a loop that hands the step pointers: per-step inputs advance by their size (the
stage samples by all but the end sample, which the next step shares), the fixed ones stay,
the state is read from the previous column of the output. Same calling convention and work
sizes as CasADi's functions (the runtime binds it the same way); the step is the one CasADi
generated into the same file, so the results are bit-identical to calling the step once per
step (tested).
"""

from __future__ import annotations

import casadi as ca

from codegen.closed_loop import PER_STEP, STAGED


def chunk_c(chunk: ca.Function, step: ca.Function, k: int) -> str:
    """C source of ``chunk`` (``k`` steps of ``step``) with its ``_work`` function."""
    name, step_name = chunk.name(), step.name()
    n_in, n_x = chunk.n_in(), step.nnz_out(0)
    assert step.n_out() == 1 and chunk.n_in() == step.n_in()
    lines = []
    for i in range(1, n_in):
        if step.name_in(i) in STAGED:  # one sample per half step, shared by neighbours
            n_s = step.size2_in(i)
            lines.append(f"    sa[{i}] = arg[{i}] + k * {(n_s - 1) * step.size1_in(i)};")
        elif step.name_in(i) in PER_STEP:
            lines.append(f"    sa[{i}] = arg[{i}] + k * {step.nnz_in(i)};")
        else:
            lines.append(f"    sa[{i}] = arg[{i}];")
    body = "\n".join(lines)
    return f"""
/* {name}: {k} steps of {step_name} in one call (codegen/chunk.py). */
CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real** sa = arg + {n_in};
  casadi_real** sr = res + 1;
  casadi_int k;
  (void)mem;
  if (!res[0]) return 1;
  for (k = 0; k < {k}; ++k) {{
    sa[0] = k ? res[0] + (k - 1) * {n_x} : arg[0];
{body}
    sr[0] = res[0] + k * {n_x};
    if ({step_name}(sa, sr, iw, w, 0)) return 1;
  }}
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}_work(casadi_int* sz_arg, casadi_int* sz_res,
    casadi_int* sz_iw, casadi_int* sz_w) {{
  if ({step_name}_work(sz_arg, sz_res, sz_iw, sz_w)) return 1;
  *sz_arg += {n_in};
  *sz_res += 1;
  return 0;
}}
"""


def _step_pointer(step: ca.Function, i: int, source: str, k: str) -> str:
    """``sa[i] = ...``: step ``k``'s own part of chunk input ``source`` for step input ``i``."""
    name = step.name_in(i)
    if name in STAGED:  # one sample per half step, shared by neighbours
        return f"    sa[{i}] = {source} + {k} * {(step.size2_in(i) - 1) * step.size1_in(i)};"
    if name in PER_STEP:
        return f"    sa[{i}] = {source} + {k} * {step.nnz_in(i)};"
    return f"    sa[{i}] = {source};"


def grad_forward_c(chunk: ca.Function, step: ca.Function, k: int) -> str:
    """C of a gradient's forward chunk (``closed_loop.gradient.grad_chunks``).

    ``k`` steps of ``step`` (inputs as the chunk's, but the last, ``start_weights``); step
    ``j``'s column goes to column ``j`` of output 0, whose first ``n_x`` entries are the next
    step's start; its terms, times ``start_weights[j]``, are summed into output 1.
    """
    name, step_name = chunk.name(), step.name()
    n_in, n_col, n_terms = chunk.n_in(), step.nnz_out(0), step.nnz_out(1)
    assert chunk.name_in(n_in - 1) == "start_weights" and step.n_in() == n_in - 1
    body = "\n".join(_step_pointer(step, i, f"arg[{i}]", "k") for i in range(1, n_in - 1))
    return f"""
/* {name}: {k} steps of {step_name}, their terms weighted and summed (codegen/chunk.py). */
CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real** sa = arg + {n_in};
  casadi_real** sr = res + 2;
  casadi_real* terms;
  casadi_int k, j, sz_arg, sz_res, sz_iw, sz_w;
  (void)mem;
  if (!res[0]) return 1;
  if ({step_name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  terms = w + sz_w;
  if (res[1]) for (j = 0; j < {n_terms}; ++j) res[1][j] = 0;
  for (k = 0; k < {k}; ++k) {{
    sa[0] = k ? res[0] + (k - 1) * {n_col} : arg[0];
{body}
    sr[0] = res[0] + k * {n_col};
    sr[1] = terms;
    if ({step_name}(sa, sr, iw, w, 0)) return 1;
    if (res[1]) for (j = 0; j < {n_terms}; ++j) res[1][j] += arg[{n_in - 1}][k] * terms[j];
  }}
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}_work(casadi_int* sz_arg, casadi_int* sz_res,
    casadi_int* sz_iw, casadi_int* sz_w) {{
  if ({step_name}_work(sz_arg, sz_res, sz_iw, sz_w)) return 1;
  *sz_arg += {n_in};
  *sz_res += 2;
  *sz_w += {n_terms};
  return 0;
}}
"""


def grad_reverse_c(chunk: ca.Function, step: ca.Function, k: int) -> str:
    """C of a gradient's reverse chunk (``closed_loop.gradient.grad_chunks``).

    Steps ``k - 1`` down to 0 of the reverse ``step``: its start state is the previous
    column of input ``x`` (``x0`` for the first), its stages (if it has them) the rest of
    its own column, its ``term_seed`` the ``term_weights`` times its ``start_weights``, its
    ``lam_next`` the previous reverse step's ``lam`` (``lam_end`` for the last step); the
    parameters' gradients are summed, the last ``lam`` is ``d_x0``.
    """
    name, step_name = chunk.name(), step.name()
    at = {n: i for i, n in enumerate(chunk.name_in())}
    n_in, n_out, n_x, n_col = chunk.n_in(), chunk.n_out(), step.nnz_in(0), chunk.size1_in(1)
    n_terms = step.nnz_in(step.index_in("term_seed"))
    lines = ["    sa[0] = k ? arg[1] + (k - 1) * " + f"{n_col} : arg[0];"]
    for i in range(1, step.n_in()):
        n = step.name_in(i)
        if n == "stages":
            lines.append(f"    sa[{i}] = arg[1] + k * {n_col} + {n_x};")
        elif n == "term_seed":
            lines.append(f"    sa[{i}] = seed;")
        elif n == "lam_next":
            lines.append(f"    sa[{i}] = k == {k - 1} ? arg[{at['lam_end']}] : lam;")
        else:
            source = STAGED.get(n, n)
            lines.append(_step_pointer(step, i, f"arg[{at[source]}]", "k"))
    sizes = [step.nnz_out(i) for i in range(1, n_out)]
    offsets = [sum(sizes[:i]) for i in range(len(sizes))]
    outs = "\n".join(f"    sr[{i + 1}] = grads + {o};" for i, o in enumerate(offsets))
    adds = "\n".join(
        f"    if (res[{i + 1}]) for (j = 0; j < {s}; ++j) res[{i + 1}][j] += grads[{o} + j];"
        for i, (s, o) in enumerate(zip(sizes, offsets, strict=True))
    )
    zero = "\n".join(
        f"  if (res[{i + 1}]) for (j = 0; j < {s}; ++j) res[{i + 1}][j] = 0;"
        for i, s in enumerate(sizes)
    )
    body = "\n".join(lines)
    tw, sw = at["term_weights"], at["start_weights"]
    return f"""
/* {name}: {k} steps of {step_name}, last to first (codegen/chunk.py). */
CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real** sa = arg + {n_in};
  casadi_real** sr = res + {n_out};
  casadi_real *seed, *lam, *lam_new, *grads, *swap;
  casadi_int k, j, sz_arg, sz_res, sz_iw, sz_w;
  (void)mem;
  if ({step_name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  seed = w + sz_w;
  lam = seed + {n_terms};
  lam_new = lam + {n_x};
  grads = lam_new + {n_x};
{zero}
  for (k = {k - 1}; k >= 0; --k) {{
{body}
    for (j = 0; j < {n_terms}; ++j) seed[j] = arg[{tw}][j] * arg[{sw}][k];
    sr[0] = lam_new;
{outs}
    if ({step_name}(sa, sr, iw, w, 0)) return 1;
{adds}
    swap = lam;
    lam = lam_new;
    lam_new = swap;
  }}
  if (res[0]) for (j = 0; j < {n_x}; ++j) res[0][j] = lam[j];
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}_work(casadi_int* sz_arg, casadi_int* sz_res,
    casadi_int* sz_iw, casadi_int* sz_w) {{
  if ({step_name}_work(sz_arg, sz_res, sz_iw, sz_w)) return 1;
  *sz_arg += {n_in};
  *sz_res += {n_out};
  *sz_w += {n_terms + 2 * n_x + sum(sizes)};
  return 0;
}}
"""


def grad_tangent_c(chunk: ca.Function, step: ca.Function, k: int) -> str:
    """C of a gradient's tangent chunk (``closed_loop.gradient.tangent_chunk``).

    ``k`` steps of the tangent ``step``: its state and tangents are the previous step's
    (``x0`` and ``dx0`` for the first), alternating between two buffers; the parameters'
    tangents stay; the terms and their tangents, times ``start_weights[k]``, are summed.
    """
    name, step_name = chunk.name(), step.name()
    at = {n: i for i, n in enumerate(chunk.name_in())}
    n_x, n_dx = step.nnz_in(step.index_in("x")), step.nnz_in(step.index_in("dx"))
    n_t, n_dt = step.nnz_out(2), step.nnz_out(3)
    lines = []
    for i in range(step.n_in()):
        n = step.name_in(i)
        if n == "x":
            lines.append(f"    sa[{i}] = x;")
        elif n == "dx":
            lines.append(f"    sa[{i}] = dx;")
        elif n.startswith("d_"):
            lines.append(f"    sa[{i}] = arg[{at[n]}];")
        else:
            lines.append(_step_pointer(step, i, f"arg[{at[STAGED.get(n, n)]}]", "k"))
    body = "\n".join(lines)
    sw = at["start_weights"]
    return f"""
/* {name}: {k} steps of {step_name}, terms and tangents weighted and summed
   (codegen/chunk.py). */
CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res,
    casadi_int* iw, casadi_real* w, int mem) {{
  const casadi_real** sa = arg + {chunk.n_in()};
  casadi_real** sr = res + 4;
  const casadi_real *x, *dx;
  casadi_real *buf, *terms, *d_terms;
  casadi_int k, j, sz_arg, sz_res, sz_iw, sz_w;
  (void)mem;
  if ({step_name}_work(&sz_arg, &sz_res, &sz_iw, &sz_w)) return 1;
  buf = w + sz_w;
  terms = buf + {2 * (n_x + n_dx)};
  d_terms = terms + {n_t};
  if (res[2]) for (j = 0; j < {n_t}; ++j) res[2][j] = 0;
  if (res[3]) for (j = 0; j < {n_dt}; ++j) res[3][j] = 0;
  x = arg[{at["x0"]}];
  dx = arg[{at["dx0"]}];
  for (k = 0; k < {k}; ++k) {{
{body}
    sr[0] = buf + (k % 2) * {n_x + n_dx};
    sr[1] = sr[0] + {n_x};
    sr[2] = terms;
    sr[3] = d_terms;
    if ({step_name}(sa, sr, iw, w, 0)) return 1;
    if (res[2]) for (j = 0; j < {n_t}; ++j) res[2][j] += arg[{sw}][k] * terms[j];
    if (res[3]) for (j = 0; j < {n_dt}; ++j) res[3][j] += arg[{sw}][k] * d_terms[j];
    x = sr[0];
    dx = sr[1];
  }}
  if (res[0]) for (j = 0; j < {n_x}; ++j) res[0][j] = x[j];
  if (res[1]) for (j = 0; j < {n_dx}; ++j) res[1][j] = dx[j];
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}_work(casadi_int* sz_arg, casadi_int* sz_res,
    casadi_int* sz_iw, casadi_int* sz_w) {{
  if ({step_name}_work(sz_arg, sz_res, sz_iw, sz_w)) return 1;
  *sz_arg += {chunk.n_in()};
  *sz_res += 4;
  *sz_w += {2 * (n_x + n_dx) + n_t + n_dt};
  return 0;
}}
"""
