"""Numbers as the JSON writers put them: whole numbers without a fraction."""

from __future__ import annotations


def json_number(x: float, digits: int | None = None) -> float | int:
    """`x` as JSON writes it compactly: a whole number (below 2**53) as an int, else the
    float; rounded first to `digits` places past the point where given (to drop float
    noise such as 0.30000000000000004), a zero then written as 0 (never -0.0)."""
    v = float(x)
    if digits is not None:
        v = float(round(v, digits))
        if v == 0.0:
            return 0
    return int(v) if v.is_integer() and abs(v) < 2**53 else v
