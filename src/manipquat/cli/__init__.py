"""The ``manipquat`` command: argument parsing, config files, exit codes, the demo scenarios."""

from .app import main

__all__ = ["main"]
