"""Render the environments' Gymnasium-style docstrings, which are Markdown, as reStructuredText.

The classes in ``sb3_hfql.envs`` document themselves as Gymnasium's do: ``## Section``
headings, pipe tables, fenced code, `code` spans and ``<sub>`` subscripts. autodoc reads every
docstring as reST, so this hook rewrites the docstrings that have a ``## Description`` line
(and only those) before Sphinx parses them. It handles what those docstrings use, no more.
"""

from __future__ import annotations

import re

# Markup that is reST already (a role such as :func:`x`, or ``literal``), then Markdown `code`.
_REST_MARKUP = re.compile(r"(:[a-z]+:`[^`]+`|``[^`]+``)")
_CODE_SPAN = re.compile(r"`([^`]+)`")
_EMPHASIS_WITH_SUBSCRIPT = re.compile(r"\*(?=\S)([^\n]*?<sub>[^\n]*?)(?<=\S)\*(?=[\s,.;:)]|$)")
_SUBSCRIPT = re.compile(r"<sub>(.*?)</sub>")
_SEPARATOR_ROW = re.compile(r"^\|[\s:|-]+\|$")
# What may stand right after the end of inline markup in reST without an escaped space.
_AFTER_MARKUP = set(" \n'\")]}>-/:.,;!?\\")


def _subscripts(text: str) -> str:
    """``x<sub>t</sub>`` -> ``x\\ :sub:`t``` (escaped spaces where reST needs a boundary)."""

    def replace(match: re.Match) -> str:
        before = match.string[match.start() - 1] if match.start() else " "
        after = match.string[match.end()] if match.end() < len(match.string) else " "
        role = f":sub:`{match.group(1)}`"
        return ("" if before.isspace() else "\\ ") + role + ("" if after in _AFTER_MARKUP else "\\ ")

    return _SUBSCRIPT.sub(replace, text)


def _plain(text: str) -> str:
    """Text outside code: drop emphasis around subscripts (reST cannot nest them), escape |."""
    text = _EMPHASIS_WITH_SUBSCRIPT.sub(r"\1", text)
    return _subscripts(text.replace("|", "\\|"))


def _inline(paragraph: str) -> str:
    """A paragraph's Markdown inline markup as reST; a code span may run over several lines."""
    out = []
    for k, part in enumerate(_REST_MARKUP.split(paragraph)):
        if k % 2:  # reST markup already
            out.append(part)
            continue
        position = 0
        for match in _CODE_SPAN.finditer(part):
            out.append(_plain(part[position : match.start()]))
            out.append(f"``{match.group(1)}``")
            position = match.end()
        out.append(_plain(part[position:]))
    return "".join(out)


def _table(rows: list[str], indent: str) -> list[str]:
    """A Markdown pipe table as a list-table; a row whose first cell is empty continues the last."""
    cells: list[list[str]] = []
    for row in rows:
        if _SEPARATOR_ROW.match(row.strip()):
            continue
        values = [value.strip() for value in row.strip().strip("|").split("|")]
        if cells and not values[0]:
            cells[-1] = [f"{old} {new}".strip() for old, new in zip(cells[-1], values, strict=True)]
        else:
            cells.append(values)
    out = [f"{indent}.. list-table::", f"{indent}   :header-rows: 1", ""]
    for row_cells in cells:
        for n, value in enumerate(row_cells):
            out.append(f"{indent}   {'* -' if n == 0 else '  -'} {_inline(value)}".rstrip())
    return [*out, ""]


def markdown_to_rest(lines: list[str]) -> list[str]:
    """The reST of a Gymnasium-style Markdown docstring (a list of lines, as autodoc gives it)."""
    out: list[str] = []
    paragraph: list[str] = []

    def flush() -> None:
        if paragraph:
            out.extend(_inline("\n".join(paragraph)).split("\n"))
            paragraph.clear()

    k = 0
    while k < len(lines):
        line = lines[k]
        stripped = line.strip()
        indent = line[: len(line) - len(line.lstrip())]
        if stripped.startswith("```"):
            flush()
            out += [f"{indent}.. code-block:: {stripped[3:].strip() or 'text'}", ""]
            k += 1
            while k < len(lines) and not lines[k].strip().startswith("```"):
                out.append(f"{indent}   {lines[k]}".rstrip())
                k += 1
            out.append("")
        elif stripped.startswith("## "):
            flush()
            out += [f"{indent}.. rubric:: {stripped[3:]}", ""]
        elif stripped.startswith("|"):
            flush()
            rows = []
            while k < len(lines) and lines[k].strip().startswith("|"):
                rows.append(lines[k])
                k += 1
            out += _table(rows, indent)
            continue
        elif not stripped:
            flush()
            out.append(line)
        else:
            paragraph.append(line)
        k += 1
    flush()
    return out


def _process_docstring(app, what, name, obj, options, lines: list[str]) -> None:
    if any(line.strip() == "## Description" for line in lines):
        lines[:] = markdown_to_rest(lines)


def setup(app):
    app.connect("autodoc-process-docstring", _process_docstring)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
