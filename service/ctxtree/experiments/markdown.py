"""Markdown pipe tables for the report (strings as they are, floats with 2 decimals)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd


def _num(x, digits: int = 2) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    if isinstance(x, float | np.floating):
        return f"{x:,.{digits}f}"
    return str(x)


def md_table(df: pd.DataFrame) -> str:
    """A pipe table (strings as they are, floats with 2 decimals)."""
    head = "| " + " | ".join(map(str, df.columns)) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(_num(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *body])
