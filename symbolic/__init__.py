"""Pure CasADi expressions of the cooperative aerial-manipulation system.

Every function here takes CasADi symbols (``casadi.SX``) and returns expressions.
Nothing in this package evaluates numbers, reads files or generates code; the
``codegen`` package wraps these expressions in named functions.
"""
