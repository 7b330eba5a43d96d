"""Wraps the ``symbolic`` expressions in named CasADi Functions and emits C into ``generated/``."""
