"""One fault in a frame, as the link tests of both parsers (tests/firmware/test_fw_link.py,
tests/host/test_framing.py) inflict it: a byte dropped, flipped, doubled, or swapped with the
next. Importable from every suite (tests/ is on the path through tests/conftest.py)."""

KINDS = ("drop", "flip", "dup", "swap")


def damage(frame: bytes, rng) -> bytes:
    fr = bytearray(frame)
    i = rng.randrange(len(fr) - 1)
    kind = rng.choice(KINDS)
    if kind == "drop":
        del fr[i]
    elif kind == "flip":
        fr[i] ^= 1 << rng.randrange(8)
    elif kind == "dup":
        fr.insert(i, fr[i])
    else:
        fr[i], fr[i + 1] = fr[i + 1], fr[i]
    return bytes(fr)
