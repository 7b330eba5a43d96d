"""C of the chunk functions: ``k`` calls of a generated RK4 step in a loop.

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
