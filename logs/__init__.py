"""MCAP logs: what a run records, and reading it back (docs/logs.md).

`logs` knows frames and episode events, not controllers' internals.
"""
