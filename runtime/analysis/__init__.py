"""A run and its figures.

``fly`` (start state, run, stop conditions, metrics) and the metrics and criterion.
"""
