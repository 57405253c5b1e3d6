"""``python -m xtalk`` runs the command-line interface."""

from .cli import main

__all__ = []

raise SystemExit(main())
