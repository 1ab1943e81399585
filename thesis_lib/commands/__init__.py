"""Subcommands of ``thesis``: one module each, each with ``register(subparsers)``."""
