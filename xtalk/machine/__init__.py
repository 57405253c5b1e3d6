"""The machine description and its physics: case files, films, coils, bodies, assembly, effects.

The lowest layer above :mod:`xtalk.errors`; it imports nothing else from xtalk.
"""
