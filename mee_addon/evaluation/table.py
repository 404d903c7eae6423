"""Evaluation rows as a Markdown table, the form the notes and weights README quote figures in."""

from __future__ import annotations


def _cell(value: object) -> str:
    return f"{value:.3g}" if isinstance(value, float) else str(value)


def markdown_table(rows: list[dict], columns: tuple[str, ...]) -> str:
    """One line per row, a cell per column (floats to 3 significant figures; absent: None)."""
    lines = ["| " + " | ".join(columns) + " |", "|---" * len(columns) + "|"]
    lines += ["| " + " | ".join(_cell(row.get(c)) for c in columns) + " |" for row in rows]
    return "\n".join(lines)
