"""The one table writer of the reports: numbers formatted once, markdown tables from DataFrames."""

from __future__ import annotations

import math

import pandas as pd


def number(value, digits: int = 10) -> str:
    """A cell's text: empty for missing values, ``digits`` significant digits for floats."""
    if value is None or value is pd.NA:
        return ""
    if isinstance(value, float):
        if math.isnan(value):
            return ""
        return f"{value:.{digits}g}"
    if isinstance(value, tuple):
        return ", ".join(number(v, digits) for v in value)
    return str(value)


def markdown_table(frame: pd.DataFrame, digits: int = 10) -> str:
    """A markdown table of the frame's columns that are not entirely empty."""
    cols = [c for c in frame.columns if not frame[c].isna().all()]
    lines = ["| " + " | ".join(str(c) for c in cols) + " |", "|" + "---|" * len(cols)]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(number(row[c], digits).replace("|", "/") for c in cols) + " |")
    return "\n".join(lines)
