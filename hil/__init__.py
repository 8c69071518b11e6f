"""The bench: controllers, the episode loop, the five-try protocol, the CLI."""
__version__ = "0.1.0"
