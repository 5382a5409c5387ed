"""The resumable SHA-256 of the firmware (firmware/src/core/sha256.c, host build) against hashlib:
fed in random pieces through sha256_absorb and finished with sha256_final_step, for random
inputs of every length 0..300, full and 6-byte (MAVLink) digests. The number of calls follows
from FIPS 180-4's padding (0x80, zeros, 8 length bytes: ceil((L + 9) / 64) blocks) and the
rule of sha256.h: a call compresses at most one block, the first block and the last block of a
digest of at most 8 bytes in two halves (two calls)."""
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


def resumable(sha, data, rng, n_out):
    """Returns the digest and the numbers of calls of sha256_absorb and sha256_final_step."""
    ctx = ctypes.create_string_buffer(CTX)
    sha.sha256_init(ctx)
    pos, absorbs = 0, 0
    while pos < len(data):
        n = rng.randint(1, len(data) - pos)
        took = sha.sha256_absorb(ctx, data[pos:pos + n], n)
        room = 64 - pos % 64  # bytes to the end of the current block
        if took == 0:  # the first block's second half
            assert pos == 64, pos
        else:
            assert took == min(n, room)  # stops only at a block's end or the data's
        pos += took
        absorbs += 1
    out = ctypes.create_string_buffer(32)
    finals = 1
    while not sha.sha256_final_step(ctx, out, n_out):
        finals += 1
    return out.raw[:n_out], absorbs, finals


def expected_calls(length, n_out):
    """Calls made by sha256_final_step, and extra sha256_absorb calls (second halves)."""
    blocks = -(-(length + 9) // 64)
    split = lambda j: j == 0 or (j == blocks - 1 and n_out <= 8)
    finals = sum(2 if split(j) else 1 for j in range(length // 64, blocks))
    if length == 64:  # the first block's second half: no data left, so in the first final call
        finals += 1
    return finals


@pytest.mark.parametrize("n_out", [32, 6])
def test_resumable_sha256_equals_hashlib_for_every_length(sha, n_out):
    rng = random.Random(7 + n_out)
    for n in range(301):
        data = bytes(rng.randrange(256) for _ in range(n))
        digest, absorbs, finals = resumable(sha, data, rng, n_out)
        assert digest == hashlib.sha256(data).digest()[:n_out], n
        assert finals == expected_calls(n, n_out), n


def test_sha256_update_and_final_are_the_same_hash(sha):
    sha.sha256_update.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint16]
    sha.sha256_final.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint8]
    sha.sha256_update.restype = sha.sha256_final.restype = None
    for n in (0, 55, 56, 63, 64, 65, 119, 128, 300):
        data = bytes(k * 7 % 256 for k in range(n))
        for n_out in (6, 32):
            ctx = ctypes.create_string_buffer(CTX)
            sha.sha256_init(ctx)
            sha.sha256_update(ctx, data, len(data))
            out = ctypes.create_string_buffer(32)
            sha.sha256_final(ctx, out, n_out)
            assert out.raw[:n_out] == hashlib.sha256(data).digest()[:n_out], (n, n_out)
