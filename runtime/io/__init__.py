"""Files in and out.

Provenance and run folders, the results (npz, JSON, summary), CSV export, command-line helpers.
"""
