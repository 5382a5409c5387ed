"""C literals for the generated units."""


def c_float(v: float) -> str:
    """A C float literal that round-trips float32 (9 significant digits), always with a point."""
    s = f"{float(v):.9g}"
    return (s if any(ch in s for ch in ".en") else s + ".0") + "F"
