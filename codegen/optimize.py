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
    previous = ca.GlobalOptions.getSimplificationOnTheFly()
    # rebuild node by node as it is: no rewriting of x*(1/y) into x/y and the like
    ca.GlobalOptions.setSimplificationOnTheFly(False)
    try:
        ins = [f.sx_in(i) for i in range(f.n_in())]
        nodes: list[SX] = []
        table: dict[tuple, int] = {}

        def number(key: tuple, build: Callable[[], SX]) -> int:
            if key not in table:
                table[key] = len(nodes)
                nodes.append(build())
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
                vn = number((op, x), lambda op=op, x=x: SX.unary(op, nodes[x]))
            else:
                x, y = value_of_slot[a[0]], value_of_slot[a[1]]
                if op in COMMUTATIVE and x > y:
                    x, y = y, x
                vn = number((op, x, y), lambda op=op, x=x, y=y: SX.binary(op, nodes[x], nodes[y]))
            value_of_slot[o[0]] = vn
        outs = [SX(f.sparsity_out(i), ca.vertcat(*r) if r else SX()) for i, r in enumerate(res)]
        return ca.Function(f.name(), ins, outs, f.name_in(), f.name_out(), {"cse": True})
    finally:
        ca.GlobalOptions.setSimplificationOnTheFly(previous)
