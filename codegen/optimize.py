"""Exact rewriting of expression graphs before code generation.

CasADi's common-subexpression elimination matches nodes by operation and operands in
order, so ``a*b`` and ``b*a`` (the ``(i, j)`` and ``(j, i)`` entries of every symmetric
product, and their derivatives) are computed twice. ``merge_commuted`` numbers every value
of a Function, puts the operands of ``+`` and ``*`` in a canonical order and rebuilds the
graph with one node per value. Floating-point ``+`` and ``*`` are commutative, so the
result is bit-identical to the input Function (tested).
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

SX = ca.SX
COMMUTATIVE = frozenset({ca.OP_ADD, ca.OP_MUL})


def merge_commuted(f: ca.Function) -> ca.Function:
    """``f`` (an SX Function) with commuted duplicates merged; same names, same values."""
    return _rebuild(f)


def trigonometry_as_input(
    f: ca.Function, source: str, indices: list[int], name: str
) -> ca.Function:
    """``f`` reading ``sin``, ``cos`` of some input entries from a new last input ``name``.

    ``name`` holds ``[sin(v_0), cos(v_0), sin(v_1), cos(v_1), ...]`` for the entries
    ``indices`` of input ``source``. Lets a caller that already computed them
    (``paper_coupling`` needs every angle's sine and cosine for the end-effectors) pass
    them on instead of calling ``sin`` twice. Raises if one of them is not used as such.
    """
    trig = SX.sym(name, 2 * len(indices))
    where = {(f.index_in(source), nz): k for k, nz in enumerate(indices)}
    found = set()

    def replace(op: int, arg_key: tuple) -> SX | None:
        k = where.get(arg_key[1:]) if arg_key[0] == "input" else None
        if k is None or op not in (ca.OP_SIN, ca.OP_COS):
            return None
        found.add((k, op))
        return trig[2 * k + (op == ca.OP_COS)]

    out = _rebuild(f, extra=(name, trig), replace=replace)
    missing = {(k, op) for k in range(len(indices)) for op in (ca.OP_SIN, ca.OP_COS)} - found
    if missing:
        raise ValueError(f"{f.name()}: no sin/cos of {source}{sorted(missing)} to replace")
    return out


def _rebuild(
    f: ca.Function,
    extra: tuple[str, SX] | None = None,
    replace: Callable[[int, tuple], SX | None] | None = None,
) -> ca.Function:
    """Rebuild ``f`` with one node per value and commuted operands in canonical order.

    ``replace(op, key_of_operand)`` may substitute a unary node; ``extra`` appends an input.
    """
    previous = ca.GlobalOptions.getSimplificationOnTheFly()
    # rebuild node by node as it is: no rewriting of x*(1/y) into x/y and the like
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        ins = [f.sx_in(i) for i in range(f.n_in())]
        nodes: list[SX] = []
        keys: list[tuple] = []
        table: dict[tuple, int] = {}

        def number(key: tuple, build: Callable[[], SX]) -> int:
            if key not in table:
                table[key] = len(nodes)
                nodes.append(build())
                keys.append(key)
            return table[key]

        value_of_slot: dict[int, int] = {}
        res = [[None] * f.sparsity_out(i).nnz() for i in range(f.n_out())]
        for k in range(f.n_instructions()):
            op, a, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
            if op == ca.OP_OUTPUT:
                res[o[0]][o[1]] = nodes[value_of_slot[a[0]]]
                continue
            if op == ca.OP_INPUT:
                vn = number(("input", a[0], a[1]), lambda a=a: ins[a[0]].nz[a[1]])
            elif op == ca.OP_CONST:
                c = f.instruction_constant(k)
                vn = number(("const", repr(c)), lambda c=c: SX(c))
            elif len(a) == 1:
                x = value_of_slot[a[0]]
                sub = replace(op, keys[x]) if replace else None
                if sub is not None:
                    vn = number(("replaced", op, x), lambda sub=sub: sub)
                else:
                    vn = number((op, x), lambda op=op, x=x: SX.unary(op, nodes[x]))
            else:
                x, y = value_of_slot[a[0]], value_of_slot[a[1]]
                if op in COMMUTATIVE and x > y:
                    x, y = y, x
                vn = number((op, x, y), lambda op=op, x=x, y=y: SX.binary(op, nodes[x], nodes[y]))
            value_of_slot[o[0]] = vn
        outs = [SX(f.sparsity_out(i), ca.vertcat(*r) if r else SX()) for i, r in enumerate(res)]
        names_in = f.name_in()
        if extra is not None:
            ins, names_in = [*ins, extra[1]], [*names_in, extra[0]]
        return ca.Function(f.name(), ins, outs, names_in, f.name_out(), {"cse": True})
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(previous)
