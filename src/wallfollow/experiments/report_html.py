"""``report.html`` beside ``report.md``: the same report as one self-contained page for a browser.

The page is ``report.md`` turned into HTML (the Markdown this package writes: headings, paragraphs,
tables, lists, code blocks, ``<details>``, links, images, bold, italics, code), every image embedded as a
data URI so the one file is the whole report, the claims' verdicts coloured, a table of contents, and
per config an animated trajectory (a GIF the caller recorded) at the end of its section. Wide tables
scroll inside their box, so the page reads at a laptop's width.
"""

from __future__ import annotations

import base64
import html
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

from wallfollow.errors import WallfollowError
from wallfollow.run.rundir import atomic_write_text

MIME = {".png": "image/png", ".gif": "image/gif", ".jpg": "image/jpeg", ".jpeg": "image/jpeg"}
VERDICT_CLASSES = {"reproduced": "yes", "not reproduced": "no", "inconclusive": "open",
                   "not measured": "none"}  # fmt: skip


@dataclass(frozen=True)
class Animation:
    """An animated trajectory for a config's section: the GIF (inside the report's folder) and its caption."""

    gif: Path
    caption: str


def write_report_html(out: Path, animations: Mapping[str, Animation] | None = None) -> Path:
    """``out/report.html`` from ``out/report.md`` and the files it shows; ``animations`` maps a config's
    name to the animation put at the end of its section. Returns the page's path."""
    out = Path(out)
    text = (out / "report.md").read_text(encoding="utf-8")
    text = _with_animations(text, out, animations or {})
    title = next((ln[2:] for ln in text.splitlines() if ln.startswith("# ")), "wallfollow report")
    rest = "\n".join(ln for ln in text.splitlines() if not ln.startswith("# "))  # the title goes first
    body = markdown_to_html(rest, lambda src: data_uri(out / src))
    page = PAGE.format(
        title=html.escape(title), heading=inline(title), style=STYLE, toc=_toc(text), body=body
    )
    path = out / "report.html"
    atomic_write_text(path, page)
    return path


def data_uri(path: Path) -> str:
    """The file as a ``data:`` URI (its type from the suffix), so the page needs no other file."""
    mime = MIME.get(path.suffix.lower(), "application/octet-stream")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise WallfollowError(
            f"cannot embed an image of the report: {exc.strerror or exc}", str(path)
        ) from None
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _with_animations(text: str, out: Path, animations: Mapping[str, Animation]) -> str:
    """``text`` with each animation's caption and image at the end of its config's section."""
    lines = text.splitlines()
    result: list[str] = []
    current: str | None = None
    for line in [*lines, "## "]:  # a last heading closes the last section
        if line.startswith("## "):
            if current is not None and current in animations:
                a = animations[current]
                rel = a.gif.relative_to(out).as_posix()
                result += [f"**{a.caption}**", "", f"![{a.caption}]({rel})", ""]
            m = re.fullmatch(r"## Config `([^`]+)`", line)
            current = m.group(1) if m else None
        result.append(line)
    return "\n".join(result[:-1])


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"


def _toc(text: str) -> str:
    items = [ln[3:] for ln in text.splitlines() if ln.startswith("## ")]
    links = "".join(f'<li><a href="#{_slug(t)}">{inline(t)}</a></li>' for t in items)
    return f'<nav><h2>Contents</h2><ol class="toc">{links}</ol></nav>' if items else ""


# ---------------------------------------------------------------------------------------------------------
# the Markdown this package writes, as HTML

_BLOCK_START = re.compile(r"(#{1,6} |\||```|- |\d+\. |!\[|<details>|</details>)")
_ITEM = {True: re.compile(r"\d+\. "), False: re.compile(r"- ")}  # ordered, unordered list items
Block = tuple[str, int]  # (HTML, index of the line after the block)


def markdown_to_html(text: str, image: Callable[[str], str]) -> str:
    """HTML of ``text``; ``image(src)`` gives each image's ``src`` (e.g. a data URI)."""
    lines = text.splitlines()
    out: list[str] = []
    i = 0
    while i < len(lines):
        if not lines[i].strip():
            i += 1
            continue
        block, i = _block(lines, i, image)
        out.append(block)
    return "\n".join(out)


def _block(lines: list[str], i: int, image: Callable[[str], str]) -> Block:
    """The block that starts at line ``i``, as HTML."""
    line = lines[i]
    if line.startswith("```"):
        end = next((j for j in range(i + 1, len(lines)) if lines[j].startswith("```")), len(lines))
        code = html.escape("\n".join(lines[i + 1 : end]))
        return f'<pre><code class="language-{html.escape(line[3:].strip())}">{code}</code></pre>', end + 1
    if m := re.match(r"(#{1,6}) (.*)", line):
        level, content = len(m.group(1)), m.group(2)
        return f'<h{level} id="{_slug(content)}">{inline(content)}</h{level}>', i + 1
    if line.startswith("|"):
        end = _run_of(lines, i, lambda ln: ln.startswith("|"))
        return _table(lines[i:end]), end
    for ordered, item in _ITEM.items():
        if item.match(line):
            end = _run_of(lines, i, item.match)
            items = "".join(f"<li>{inline(item.sub('', ln, count=1))}</li>" for ln in lines[i:end])
            return (f"<ol>{items}</ol>" if ordered else f"<ul>{items}</ul>"), end
    if m := re.fullmatch(r"!\[([^\]]*)\]\(([^)]+)\)", line.strip()):
        src = html.escape(image(m.group(2)))
        return f'<figure><img src="{src}" alt="{html.escape(m.group(1))}"></figure>', i + 1
    if m := re.fullmatch(r"<details><summary>(.*)</summary>", line.strip()):
        return f"<details><summary>{inline(m.group(1))}</summary>", i + 1
    if line.strip() == "</details>":
        return "</details>", i + 1
    end = _run_of(lines, i, lambda ln: bool(ln.strip()) and not _BLOCK_START.match(ln), first=True)
    return f"<p>{inline(' '.join(ln.strip() for ln in lines[i:end]))}</p>", end


def _run_of(lines: list[str], start: int, keep: Callable[[str], object], first: bool = False) -> int:
    """The end of the run of lines from ``start`` that ``keep`` accepts (the first always, if ``first``)."""
    end = start + 1 if first else start
    while end < len(lines) and keep(lines[end]):
        end += 1
    return end


def _cells(row: str) -> list[str]:
    return [c.strip() for c in row.strip().strip("|").split("|")]


def _table(rows: list[str]) -> str:
    """A Markdown table (header, separator, rows) as HTML, in a box that scrolls when too wide."""
    head = "".join(f"<th>{inline(c)}</th>" for c in _cells(rows[0]))
    body = "".join(
        "<tr>" + "".join(f"<td>{inline(c)}</td>" for c in _cells(r)) + "</tr>"
        for r in rows[2:]
        if not re.fullmatch(r"\|?[-:| ]+\|?", r)
    )
    return f'<div class="table"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def inline(text: str) -> str:
    """Inline Markdown as HTML: code spans, links, bold (verdicts coloured), italics; the rest escaped."""
    parts = text.split("`")
    out = []
    for k, part in enumerate(parts):
        if k % 2 == 1 and k < len(parts) - 1:  # inside a code span
            out.append(f"<code>{html.escape(part)}</code>")
            continue
        s = html.escape(part if k % 2 == 0 else "`" + part, quote=False)
        s = re.sub(r"\[([^\]]+)\]\(([^)\s]+)\)", r'<a href="\2">\1</a>', s)
        s = re.sub(r"\*\*(.+?)\*\*", _strong, s)
        s = re.sub(r"(?<![\w*])\*(?!\s)(.+?)(?<!\s)\*(?![\w*])", r"<em>\1</em>", s)
        out.append(s)
    return "".join(out)


def _strong(m: re.Match[str]) -> str:
    content = m.group(1)
    verdict = VERDICT_CLASSES.get(content)
    return (
        f'<strong class="verdict {verdict}">{content}</strong>' if verdict else f"<strong>{content}</strong>"
    )


PAGE = """<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>{title}</title>
<style>{style}</style>
</head>
<body>
<main>
<h1>{heading}</h1>
{toc}
{body}
</main>
</body>
</html>
"""

STYLE = """
:root { color-scheme: light; --ink: #1d1f23; --muted: #5b6270; --rule: #d9dce1; --band: #f5f6f8; }
* { box-sizing: border-box; }
body { margin: 0; font: 15px/1.55 system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; color: var(--ink);
       background: #fff; }
main { max-width: 72rem; margin: 0 auto; padding: 1.5rem 2rem 4rem; }
h1 { font-size: 1.7rem; line-height: 1.25; margin: 0.5rem 0 1rem; }
h2 { font-size: 1.35rem; margin: 2.5rem 0 0.75rem; padding-top: 0.5rem; border-top: 1px solid var(--rule); }
h3 { font-size: 1.1rem; margin: 1.75rem 0 0.5rem; }
p, li { max-width: 62rem; }
nav h2 { border: 0; margin-top: 0.5rem; font-size: 1.1rem; }
.toc { columns: 2; margin: 0 0 1rem; }
code { font: 0.86em/1.4 ui-monospace, SFMono-Regular, Menlo, Consolas, monospace; background: var(--band);
       padding: 0.05em 0.3em; border-radius: 3px; }
pre { background: var(--band); padding: 0.75rem 1rem; overflow-x: auto; border-radius: 4px; }
pre code { background: none; padding: 0; }
.table { overflow-x: auto; margin: 0.75rem 0 1.25rem; border: 1px solid var(--rule); border-radius: 4px; }
table { border-collapse: collapse; font-size: 0.86rem; width: max-content; min-width: 100%; }
th, td { padding: 0.35rem 0.7rem; border-bottom: 1px solid var(--rule); text-align: left;
         white-space: nowrap; }
th { background: var(--band); position: sticky; top: 0; }
tbody tr:nth-child(even) { background: #fafbfc; }
figure { margin: 0.5rem 0 1.5rem; }
img { display: block; max-width: 100%; height: auto; border: 1px solid var(--rule); border-radius: 4px; }
.verdict { padding: 0.05em 0.4em; border-radius: 3px; white-space: nowrap; }
.verdict.yes { background: #d8f3dc; color: #1b5e20; }
.verdict.no { background: #fde2e1; color: #8e1b17; }
.verdict.open { background: #fff1c9; color: #6d4c00; }
.verdict.none { background: #e9ebef; color: var(--muted); }
details { margin: 0.75rem 0; }
summary { cursor: pointer; color: var(--muted); }
a { color: #1f5fbf; }
@media (max-width: 800px) { main { padding: 1rem; } .toc { columns: 1; } }
"""
