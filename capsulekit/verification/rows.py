"""Validation rows: what every ``capsulekit validate`` case yields, one measured quantity each."""

from __future__ import annotations

Row = dict[str, object]
"""``{"case", "quantity", "measured", "reference", "rel_error", "note"}``."""


def row(case: str, quantity: str, measured: float, reference: float | None = None, note: str = "") -> Row:
    """One row; ``rel_error`` is |measured − reference|/|reference| where there is a nonzero reference."""
    rel = None if reference in (None, 0.0) else abs(measured - reference) / abs(reference)  # type: ignore[operator]
    return {"case": case, "quantity": quantity, "measured": measured, "reference": reference,
            "rel_error": rel, "note": note}
