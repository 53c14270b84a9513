"""What every table layout is built from: :class:`Table` (a titled grid with Markdown and CSV forms) and the record selectors."""

from __future__ import annotations

import csv
import io
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .methods import ORACLE_NOTE, SEARCH_NOTE, Method
from .testsets import KINDS

#: E_v multipliers of the paper's Table 2, per kind.
E_V_SCALE = {"simple": 1e3, "complex": 1e4}
E_V_UNIT = {"simple": "x1e-3", "complex": "x1e-4"}
#: Table 3's rows: architecture -> the paper's variant name, in the paper's order.
NOISE_NAMES = ("weak", "medium", "strong")
GEOMETRY_NAMES = ("smooth", "curved", "small edge", "large edge")


def category_name(category: int) -> str:
    """Table 1 name of a category 1..12, e.g. ``3 weak noise, small edge``."""
    noise, geometry = divmod(category - 1, 4)
    return f"{category} {NOISE_NAMES[noise]} noise, {GEOMETRY_NAMES[geometry]}"


@dataclass
class Table:
    """A titled grid of cells; floats print with ``digits`` decimals in Markdown and 6 significant digits in CSV."""

    key: str
    title: str
    columns: list[str]
    rows: list[list[Any]]
    notes: list[str] = field(default_factory=list)
    digits: int = 2
    #: False: written as CSV only (a long per-case listing), left out of its layout's Markdown.
    in_markdown: bool = True

    def _cell(self, value: Any, markdown: bool) -> str:
        if value is None:
            return "\u2013" if markdown else ""
        if isinstance(value, float):
            return f"{value:.{self.digits}f}" if markdown else f"{value:.6g}"
        return str(value)

    def markdown(self) -> str:
        lines = [f"### {self.title}", "", "| " + " | ".join(self.columns) + " |", "|" + "---|" * len(self.columns)]
        lines += ["| " + " | ".join(self._cell(v, True) for v in row) + " |" for row in self.rows]
        if not self.rows:
            lines.append("| " + " | ".join(["(none)"] + [""] * (len(self.columns) - 1)) + " |")
        return "\n".join(lines + [""] + [f"{note}  " for note in self.notes]).rstrip() + "\n"

    def csv(self) -> str:
        out = io.StringIO()
        writer = csv.writer(out, lineterminator="\n")
        writer.writerow(self.columns)
        writer.writerows([[self._cell(v, False) for v in row] for row in self.rows])
        return out.getvalue()


def _mean(values: Sequence[float]) -> float | None:
    return float(np.mean(values)) if len(values) else None


def _of(records: Sequence[Mapping], **match: Any) -> list[Mapping]:
    return [r for r in records if all(r.get(k) == v for k, v in match.items())]


def level_mean(records: Sequence[Mapping], metric: str, scale: float = 1.0) -> float | None:
    """Mean of ``metric`` over the records (one per mesh), times ``scale``."""
    value = _mean([r[metric] for r in records])
    return None if value is None else value * scale


def level_average(records: Sequence[Mapping], metric: str, levels: Sequence[float | None], scale: float = 1.0) -> float | None:
    """The ``ave`` column: mean over the levels that have records of the per-level means."""
    means = [m for m in (level_mean(_of(records, level=level), metric, scale) for level in levels) if m is not None]
    return _mean(means)


def _notes(methods: Sequence[Method], extra: Sequence[str] = ()) -> list[str]:
    oracle = [ORACLE_NOTE] if any(m.oracle for m in methods) else []
    return list(extra) + oracle + ([SEARCH_NOTE] if any(m.bounds is not None for m in methods) else [])


def _kinds(records: Sequence[Mapping]) -> list[str]:
    return [k for k in KINDS if _of(records, kind=k)]
