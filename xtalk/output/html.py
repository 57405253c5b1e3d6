"""A report as one self-contained HTML page (figures embedded as PNG, tables as real text)."""

from __future__ import annotations

import base64

from .. import __version__
from .document import (
    Block,
    Figure,
    Report,
    Table,
    Text,
    _e,
)

__all__ = [
    "html",
]


_CSS = """
body { font-family: sans-serif; max-width: 70em; margin: 1em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; margin-top: 2em; }
table { border-collapse: collapse; margin: 0.8em 0; font-size: 0.85em; }
caption { text-align: left; font-style: italic; padding-bottom: 0.3em; }
th, td { border: 1px solid #bbb; padding: 0.2em 0.5em; text-align: left; vertical-align: top; }
th { background: #eee; } table.summary { font-size: 1em; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
figcaption { font-size: 0.85em; font-style: italic; }
.row { display: flex; gap: 0.5em; } .row figure { flex: 1; min-width: 0; }
p.unavailable { color: #875; font-style: italic; }
nav ol { columns: 2; } footer { margin-top: 3em; font-size: 0.8em; color: #777; }
"""


def _html_block(b: Block) -> str:
    if isinstance(b, Text):
        return f'<p class="unavailable">{_e(b.text)}</p>' if b.unavailable else f"<p>{_e(b.text)}</p>"
    if isinstance(b, Table):
        head = "".join(f"<th>{_e(h)}</th>" for h in b.header)
        body = "".join("<tr>" + "".join(f"<td>{_e(c)}</td>" for c in row) + "</tr>" for row in b.rows)
        cap = f"<caption>{_e(b.caption)}</caption>" if b.caption else ""
        cls = ' class="summary"' if b.emphasis else ""
        return f"<table{cls}>{cap}<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    if isinstance(b, Figure):
        w, h = b.size_px
        src = "data:image/png;base64," + base64.b64encode(b.png).decode("ascii")
        return (
            f'<figure><img src="{src}" width="{w}" height="{h}" alt="{_e(b.caption)}">'
            f"<figcaption>{_e(b.caption)}</figcaption></figure>"
        )
    return '<div class="row">' + "".join(_html_block(f) for f in b.figures) + "</div>"


def html(report: Report) -> str:
    """The report as one self-contained HTML page (figures inline, no scripts, no external resources).

    Parameters
    ----------
    report : Report
        The report (:func:`case_report`, :func:`paper_report`).

    """
    toc = "".join(f'<li><a href="#s{k}">{_e(s.title)}</a></li>' for k, s in enumerate(report.sections, 1))
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{_e(report.title)}</title><style>{_CSS}</style></head><body>",
        f"<h1>{_e(report.title)}</h1>",
        f"<nav><ol>{toc}</ol></nav>",
    ]
    for k, s in enumerate(report.sections, 1):
        parts.append(f'<section id="s{k}"><h2>{k}. {_e(s.title)}</h2>')
        parts += [_html_block(b) for b in s.blocks]
        parts.append("</section>")
    parts.append(f"<footer>Written by xtalk {__version__}.</footer></body></html>")
    return "\n".join(parts)
