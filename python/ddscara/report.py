"""A small document model for the reproduction report, rendered as Markdown and as HTML.

The report is a list of blocks (headings, paragraphs, tables, figures, notes and errors). The
Markdown refers to figures by relative path; the HTML embeds them as base64 data URIs so that the
single file opens anywhere (no network, no scripts).
"""
from __future__ import annotations

import base64
import html
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence, Union


@dataclass
class Heading:
    """A section heading; level 1 is the title."""

    text: str
    level: int = 2


@dataclass
class Paragraph:
    """Running text with light inline markup: ``**bold**``, ```code```, ``*italic*``."""

    text: str


@dataclass
class Table:
    """A table of already formatted cells."""

    header: Sequence[str]
    rows: Sequence[Sequence[str]]
    caption: str = ""


@dataclass
class Figure:
    """A PNG figure by path relative to the report directory."""

    path: str
    caption: str


@dataclass
class Note:
    """A highlighted comparison sentence; ``kind`` is ``agree``, ``differ`` or ``info``."""

    text: str
    kind: str = "info"


@dataclass
class Error:
    """A section that could not be computed; rendered loudly in both formats."""

    section: str
    message: str


@dataclass
class DataLinks:
    """Links to the data files behind a figure or table (relative paths)."""

    paths: Sequence[str]


Block = Union[Heading, Paragraph, Table, Figure, Note, Error, DataLinks]


@dataclass
class Report:
    """An ordered list of blocks with a title."""

    title: str
    blocks: list[Block] = field(default_factory=list)

    def add(self, block: Block) -> None:
        """Appends one block."""
        self.blocks.append(block)

    @property
    def errors(self) -> list[Error]:
        """The sections that failed."""
        return [b for b in self.blocks if isinstance(b, Error)]

    # ---------------------------------------------------------------- Markdown
    def to_markdown(self) -> str:
        """The report as GitHub-flavoured Markdown."""
        out: list[str] = [f"# {self.title}", ""]
        for b in self.blocks:
            if isinstance(b, Heading):
                out += [f"{'#' * max(b.level, 2)} {b.text}", ""]
            elif isinstance(b, Paragraph):
                out += [b.text, ""]
            elif isinstance(b, Table):
                if b.caption:
                    out += [f"*{b.caption}*", ""]
                out.append("| " + " | ".join(_md_cell(h) for h in b.header) + " |")
                out.append("|" + "|".join("---" for _ in b.header) + "|")
                for r in b.rows:
                    out.append("| " + " | ".join(_md_cell(c) for c in r) + " |")
                out.append("")
            elif isinstance(b, Figure):
                out += [f"![{_md_alt(b.caption)}]({b.path})", "", f"*{b.caption}*", ""]
            elif isinstance(b, Note):
                mark = {"agree": "Agreement", "differ": "Difference"}.get(b.kind, "Note")
                out += [f"> **{mark}:** {b.text}", ""]
            elif isinstance(b, Error):
                out += [f"> **ERROR in {b.section}:** {b.message}", ""]
            elif isinstance(b, DataLinks):
                out += ["Data: " + ", ".join(f"[`{p}`]({p})" for p in b.paths), ""]
        return "\n".join(out).rstrip() + "\n"

    # -------------------------------------------------------------------- HTML
    def to_html(self, base_dir: Optional[Path] = None) -> str:
        """A self-contained HTML page; figures under ``base_dir`` are embedded as data URIs."""
        body: list[str] = []
        toc: list[str] = []
        n_sec = 0
        for b in self.blocks:
            if isinstance(b, Heading):
                if b.level <= 2:
                    n_sec += 1
                    anchor = f"s{n_sec}"
                    toc.append(f'<li><a href="#{anchor}">{html.escape(b.text)}</a></li>')
                    body.append(f'<h2 id="{anchor}">{html.escape(b.text)}</h2>')
                else:
                    body.append(f"<h{b.level}>{html.escape(b.text)}</h{b.level}>")
            elif isinstance(b, Paragraph):
                body.append(f"<p>{_inline_html(b.text)}</p>")
            elif isinstance(b, Table):
                cap = f"<caption>{_inline_html(b.caption)}</caption>" if b.caption else ""
                head = "".join(f"<th>{_inline_html(h)}</th>" for h in b.header)
                rows = "".join(
                    "<tr>" + "".join(f"<td>{_inline_html(c)}</td>" for c in r) + "</tr>" for r in b.rows
                )
                body.append(f'<table>{cap}<thead><tr>{head}</tr></thead><tbody>{rows}</tbody></table>')
            elif isinstance(b, Figure):
                src = html.escape(b.path)
                if base_dir is not None:
                    p = base_dir / b.path
                    if p.is_file():
                        src = "data:image/png;base64," + base64.b64encode(p.read_bytes()).decode("ascii")
                body.append(
                    f'<figure><img src="{src}" alt="{html.escape(b.caption)}">'
                    f"<figcaption>{_inline_html(b.caption)}</figcaption></figure>"
                )
            elif isinstance(b, Note):
                mark = {"agree": "Agreement", "differ": "Difference"}.get(b.kind, "Note")
                body.append(f'<div class="note {b.kind}"><b>{mark}:</b> {_inline_html(b.text)}</div>')
            elif isinstance(b, Error):
                body.append(
                    f'<div class="note error"><b>ERROR in {html.escape(b.section)}:</b> '
                    f"{_inline_html(b.message)}</div>"
                )
            elif isinstance(b, DataLinks):
                links = ", ".join(f'<a href="{html.escape(p)}"><code>{html.escape(p)}</code></a>' for p in b.paths)
                body.append(f'<p class="data">Data: {links}</p>')
        nav = f'<nav><b>Contents</b><ul>{"".join(toc)}</ul></nav>' if toc else ""
        return (
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f"<title>{html.escape(self.title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n<main>\n"
            + f"<h1>{html.escape(self.title)}</h1>\n"
            + nav
            + "\n"
            + "\n".join(body)
            + "\n</main>\n</body>\n</html>\n"
        )


_CSS = """
body{margin:0;background:#f5f6f8;color:#1d2330;font:15px/1.55 system-ui,-apple-system,"Segoe UI",
"DejaVu Sans",sans-serif}
main{max-width:1020px;margin:0 auto;padding:24px 32px 64px;background:#fff;box-shadow:0 0 12px #0001}
h1{font-size:28px;margin:8px 0 4px;color:#14213d}
h2{font-size:21px;margin:36px 0 8px;padding-top:8px;border-top:2px solid #e3e7ee;color:#14213d}
h3{font-size:17px;margin:20px 0 6px}
nav{background:#f0f3f8;border-radius:6px;padding:8px 16px;margin:12px 0 8px;font-size:14px}
nav ul{margin:4px 0;padding-left:4px;columns:2;list-style:none}
nav a{color:#24508f;text-decoration:none}
table{border-collapse:collapse;margin:10px 0 14px;font-size:14px;font-variant-numeric:tabular-nums}
caption{caption-side:top;text-align:left;font-style:italic;padding-bottom:4px;color:#445}
th,td{border:1px solid #d5dae3;padding:4px 10px;text-align:right}
th{background:#eef1f6;text-align:center}
td:first-child,td:nth-child(2){text-align:left}
figure{margin:14px 0;text-align:center}
figure img{max-width:100%;height:auto;border:1px solid #e3e7ee}
figcaption{font-size:13.5px;color:#445;margin-top:4px;text-align:left}
.note{border-left:4px solid #8a9bb5;background:#f3f5f9;padding:6px 12px;margin:10px 0;font-size:14.5px}
.note.agree{border-color:#2e8b57;background:#eef8f1}
.note.differ{border-color:#d08c1c;background:#fdf6e9}
.note.error{border-color:#c62828;background:#fdecec;color:#7a1010;font-weight:500}
code{background:#f0f2f5;padding:0 3px;border-radius:3px;font-size:90%}
p.data{font-size:13px;color:#556}
"""


def _md_cell(s: str) -> str:
    return str(s).replace("|", "\\|").replace("\n", " ")


def _md_alt(s: str) -> str:
    return re.sub(r"[\[\]*`]", "", s)


def _inline_html(s: str) -> str:
    t = html.escape(str(s), quote=False)
    t = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', t)
    t = re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    t = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", t)
    t = re.sub(r"(?<![*\w])\*([^*\s][^*]*)\*(?![*\w])", r"<i>\1</i>", t)
    return t
