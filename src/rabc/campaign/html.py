"""A campaign's report as one self-contained HTML page (``report.html``): figures embedded.

The page needs no other file and no network: its figures are PNG images inside it (``data:``
addresses), its style is in its head. It is written atomically.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .._io import atomic_write_text

__all__ = ["HtmlPage", "write_html"]

_STYLE = """
body { font-family: system-ui, sans-serif; max-width: 1100px; margin: 2em auto; padding: 0 1em;
       color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.6em 0; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: right;
         max-width: 9em; overflow-wrap: anywhere; }
th:first-child, td:first-child { text-align: left; max-width: 16em; }
th { background: #f2f2f2; }
.share { font-size: 1.5em; margin: 0.4em 0; }
.pass { color: #1a7f37; } .fail { color: #c62828; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { font-size: 0.9em; color: #555; }
"""


@dataclass
class HtmlPage:
    """The parts of the page, in order: a title, paragraphs, and sections of paragraphs,
    tables and figures."""

    title: str
    intro: list[str] = field(default_factory=list)
    sections: list[tuple[str, list]] = field(default_factory=list)

    def section(self, heading: str) -> list:
        """A new section; append to it ``("p", text)``, ``("share", text, passed)``,
        ``("table", head, rows)`` or ``("figure", png bytes, caption)``."""
        parts: list = []
        self.sections.append((heading, parts))
        return parts


def _table(head: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    th = "".join(f"<th>{html.escape(str(h))}</th>" for h in head)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table><thead><tr>{th}</tr></thead><tbody>{body}</tbody></table>"


def _part(p: tuple) -> str:
    kind = p[0]
    if kind == "p":
        return f"<p>{html.escape(p[1])}</p>"
    if kind == "share":
        cls = "pass" if p[2] else "fail"
        return f'<p class="share {cls}">{html.escape(p[1])}</p>'
    if kind == "table":
        return _table(p[1], p[2])
    if kind == "figure":
        data = base64.b64encode(p[1]).decode("ascii")
        cap = html.escape(p[2])
        return (f'<figure><img src="data:image/png;base64,{data}" alt="{cap}">'
                f"<figcaption>{cap}</figcaption></figure>")
    raise ValueError(f"unknown part {kind!r} of an HTML page")


def write_html(page: HtmlPage, path: str | Path) -> None:
    """Write ``page`` to ``path`` (atomically).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> page = HtmlPage("Campaign: demo", ["3 runs"])
    >>> page.section("Acceptance").append(("table", ["criterion", "runs"], [["iae <= 1", 2]]))
    >>> f = pathlib.Path(tempfile.mkdtemp()) / "report.html"
    >>> write_html(page, f)
    >>> "<td>iae &lt;= 1</td>" in f.read_text()
    True
    """
    out = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
           f"<title>{html.escape(page.title)}</title><style>{_STYLE}</style></head><body>",
           f"<h1>{html.escape(page.title)}</h1>"]
    out += [f"<p>{html.escape(t)}</p>" for t in page.intro]
    for heading, parts in page.sections:
        out.append(f"<section><h2>{html.escape(heading)}</h2>")
        out += [_part(p) for p in parts]
        out.append("</section>")
    out.append("</body></html>")
    atomic_write_text(path, "\n".join(out) + "\n")
