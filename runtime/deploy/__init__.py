"""The controller beyond Python.

C packages through ctypes, software in the loop, the Cortex-M7 build, the MuJoCo model.
"""
