"""The numerical core.

The compiled library, the closed loop in C, records, trajectory, wind, geometry, the hover
start.
"""
