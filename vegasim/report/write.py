"""report.html (one self-contained file) and report.md (Markdown with PNGs beside it).

Both hold the same sections in the same order: what was run, the headline table, the
figures (each with a sentence saying how to read it), the detail table and where the run
directories are. report.html embeds every image as base64 and has its style inline: it
fetches nothing, so it can be mailed or opened offline.
"""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .tables import Table

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,sans-serif;max-width:1180px;margin:2em auto;
padding:0 1em;color:#222;line-height:1.45}
h1{font-size:1.6em;margin-bottom:.2em}h2{font-size:1.25em;margin-top:1.8em;border-bottom:1px solid #ddd}
table{border-collapse:collapse;margin:.8em 0;font-size:.9em}
th,td{border:1px solid #ccc;padding:.3em .6em;text-align:right;white-space:nowrap}
thead th{background:#f3f3f3}th.grp{text-align:center}tbody th{text-align:left;font-weight:600}
caption{caption-side:bottom;text-align:left;font-size:.85em;color:#555;padding-top:.4em;white-space:normal}
figure{margin:1em 0}img{max-width:100%;height:auto;border:1px solid #eee}
figcaption{font-size:.9em;color:#444;margin-top:.3em}.note{background:#fff8e1;border-left:4px solid #f0b400;
padding:.5em .8em;font-size:.92em}code{background:#f4f4f4;padding:0 .2em}ul.gaps{font-size:.95em}
.scroll{overflow-x:auto}
"""


@dataclass
class Figure:
    """A figure of the report: a PNG file and what it shows."""

    name: str
    title: str
    caption: str
    png: Path


@dataclass
class Section:
    title: str
    text: str = ""
    tables: list[Table] = field(default_factory=list)
    figures: list[Figure] = field(default_factory=list)
    bullets: list[str] = field(default_factory=list)


def save_figure(fig: Any, path: Path) -> Path:
    """Save a matplotlib figure as PNG and close it (figures hold a lot of memory)."""
    import matplotlib.pyplot as plt

    path.parent.mkdir(parents=True, exist_ok=True)
    # A lighter zlib level: the report's PNGs save several times faster for a few % more bytes.
    fig.savefig(path, format="png", pil_kwargs={"compress_level": 3})
    plt.close(fig)
    return path


def write_html(path: Path, title: str, intro: str, note: str, sections: Sequence[Section]) -> Path:
    e = html.escape
    out = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{e(title)}</title>",
        f"<style>{CSS}</style></head><body>",
        f"<h1>{e(title)}</h1>",
        f"<p>{e(intro)}</p>",
        f'<p class="note">{e(note)}</p>',
    ]
    for s in sections:
        out.append(f"<h2>{e(s.title)}</h2>")
        if s.text:
            out.append(f"<p>{e(s.text)}</p>")
        for t in s.tables:
            out.append(f'<div class="scroll">{t.html()}</div>')
        if s.bullets:
            out.append(
                '<ul class="gaps">' + "".join(f"<li>{e(b)}</li>" for b in s.bullets) + "</ul>"
            )
        for f in s.figures:
            data = base64.b64encode(f.png.read_bytes()).decode("ascii")
            out.append(
                f'<figure id="{e(f.name)}"><img alt="{e(f.title)}" src="data:image/png;base64,{data}">'
                f"<figcaption><b>{e(f.title)}.</b> {e(f.caption)}</figcaption></figure>"
            )
    out.append("</body></html>")
    path.write_text("\n".join(out) + "\n", encoding="utf-8")
    return path


def write_markdown(
    path: Path, title: str, intro: str, note: str, sections: Sequence[Section]
) -> Path:
    out = [f"# {title}", "", intro, "", f"> {note}", ""]
    for s in sections:
        out += [f"## {s.title}", ""]
        if s.text:
            out += [s.text, ""]
        for t in s.tables:
            out += [t.markdown(), ""]
        out += [f"- {b}" for b in s.bullets] + ([""] if s.bullets else [])
        for f in s.figures:
            rel = f.png.relative_to(path.parent).as_posix()
            out += [f"![{f.title}]({rel})", "", f"*{f.title}.* {f.caption}", ""]
    path.write_text("\n".join(out), encoding="utf-8")
    return path
