"""The resumable SHA-256 of the firmware (firmware/src/core/sha256.c, host build) against hashlib:
fed in random pieces through sha256_absorb (one compression per call at most) and finished with
sha256_final_step (one compression per call), for random inputs of every length 0..300."""
import ctypes
import hashlib
import random

import pytest

CTX = 128  # sha256_t is 101 bytes on the AVR (struct padding on the host: at most 112)


@pytest.fixture(scope="module")
def sha(core):
    core.sha256_init.argtypes = [ctypes.c_void_p]
    core.sha256_init.restype = None
    core.sha256_absorb.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint16]
    core.sha256_absorb.restype = ctypes.c_uint16
    core.sha256_final_step.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint8]
    core.sha256_final_step.restype = ctypes.c_uint8
    return core


def resumable(sha, data, rng):
    """Returns the digest and the number of calls that each did at most one compression."""
    ctx = ctypes.create_string_buffer(CTX)
    sha.sha256_init(ctx)
    pos, calls = 0, 0
    while pos < len(data):
        n = rng.randint(1, len(data) - pos)
        took = sha.sha256_absorb(ctx, data[pos:pos + n], n)
        room = 64 - pos % 64  # bytes to the end of the current block
        assert 1 <= took <= min(n, room)
        assert took == min(n, room)  # stops only at a block's end (its compression) or data's
        pos += took
        calls += 1
    out = ctypes.create_string_buffer(32)
    steps = 1
    while not sha.sha256_final_step(ctx, out, 32):
        steps += 1
    return out.raw, steps


def test_resumable_sha256_equals_hashlib_for_every_length(sha):
    rng = random.Random(7)
    for n in range(301):
        data = bytes(rng.randrange(256) for _ in range(n))
        digest, steps = resumable(sha, data, rng)
        assert digest == hashlib.sha256(data).digest(), n
        # FIPS 180-4 padding: 0x80 + 8 length bytes; a second block when they do not fit
        assert steps == (2 if n % 64 >= 56 else 1), n


def test_truncated_digest_is_the_prefix(sha):
    ctx = ctypes.create_string_buffer(CTX)
    sha.sha256_init(ctx)
    assert sha.sha256_absorb(ctx, b"abc", 3) == 3
    out = ctypes.create_string_buffer(6)
    assert sha.sha256_final_step(ctx, out, 6) == 1
    assert out.raw == hashlib.sha256(b"abc").digest()[:6]
