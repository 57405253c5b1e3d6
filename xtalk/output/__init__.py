"""What people look at or take away: ``--json`` summaries, exports, figures, HTML and PDF reports.

Draws and writes what :mod:`xtalk.analysis` computed (imports: any lower layer, never :mod:`xtalk.cli`).
"""
