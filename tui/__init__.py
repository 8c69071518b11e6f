"""The terminal UI: a view and a remote control over `hil` (docs/tui.md)."""
