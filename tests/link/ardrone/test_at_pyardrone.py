"""Independent peer: pyardrone's AT encoder gives byte-identical strings to ours.

pyardrone (PyPI, afq984/pyardrone) packs commands with `command._pack(seq)`. Over a few
thousand seeded random commands and sequence numbers, each of our encodings must equal its
bytes exactly. One deliberate difference is kept out of the inputs: pyardrone writes CONFIG
strings through `json.dumps`, which escapes a backslash; the drone does no JSON unescaping,
so we send the character as it is.
"""

from __future__ import annotations

import random
import string
import warnings
from typing import Any

from groundstation.link.ardrone.at import (
    INT32_MAX,
    INT32_MIN,
    AtCommand,
    AtWriter,
    Calib,
    Comwdg,
    ConfigIds,
    Ctrl,
    Ftrim,
    Pcmd,
    PcmdMag,
    Ref,
    config,
    encode_command,
)

with warnings.catch_warnings():
    # pyardrone 0.6.1's docstrings hold invalid escapes ("\\*"), a warning when first compiled.
    warnings.simplefilter("ignore", DeprecationWarning)
    from pyardrone import at as pyat  # type: ignore[import-untyped]

SEED = 20240607
CASES = 4000
TEXT = "".join(c for c in string.printable if c not in '"\\\r\n\t\x0b\x0c')
SPECIAL_FLOATS = [0.0, -0.0, 1.0, -1.0, 0.5, -0.8, 0.1, 1e-40, -1e-45, 5e-324, 0.999999999]


def _unit_float(rng: random.Random) -> float:
    return rng.choice(SPECIAL_FLOATS) if rng.random() < 0.2 else rng.uniform(-1.0, 1.0)


def _text(rng: random.Random, longest: int) -> str:
    return "".join(rng.choice(TEXT) for _ in range(rng.randint(0, longest)))


def _hex_id(rng: random.Random) -> str:
    return "".join(rng.choice("0123456789abcdefABCDEF") for _ in range(8))


def random_pair(rng: random.Random) -> tuple[AtCommand, Any]:
    """One command, as ours and as pyardrone's, with the same arguments."""
    kind = rng.randrange(9)
    if kind == 0:
        takeoff, emergency = rng.random() < 0.5, rng.random() < 0.5
        bits = (pyat.REF.input.start if takeoff else 0) | (
            pyat.REF.input.select if emergency else 0
        )
        return Ref(takeoff, emergency), pyat.REF(bits)
    if kind == 1:
        flags = rng.randrange(8)
        values = [_unit_float(rng) for _ in range(4)]
        return Pcmd(flags, *values), pyat.PCMD(flags, *values)
    if kind == 2:
        flags = rng.randrange(8)
        values = [_unit_float(rng) for _ in range(6)]
        return PcmdMag(flags, *values), pyat.PCMD_MAG(flags, *values)
    if kind == 3:
        return Ftrim(), pyat.FTRIM()
    if kind == 4:
        key = f"{_text(rng, 12)}:{_text(rng, 20)}"
        choices: list[str | bool | int | float] = [
            rng.random() < 0.5, rng.randint(-10**6, 10**6), rng.uniform(-100, 100), _text(rng, 60)
        ]
        value = rng.choice(choices)
        return config(key, value), pyat.CONFIG(key, value)
    if kind == 5:
        ids = [_hex_id(rng) for _ in range(3)]
        return ConfigIds(*ids), pyat.CONFIG_IDS(*ids)
    if kind == 6:
        return Comwdg(), pyat.COMWDG()
    if kind == 7:
        device = rng.randint(INT32_MIN, INT32_MAX)
        return Calib(device), pyat.CALIB(device)
    mode = rng.randrange(7)
    return Ctrl(mode), pyat.CTRL(mode)


def test_byte_identical_to_pyardrone_over_random_commands() -> None:
    rng = random.Random(SEED)
    mismatches = []
    for _ in range(CASES):
        ours, theirs = random_pair(rng)
        sequence = rng.randint(0, INT32_MAX)
        if encode_command(ours, sequence) != theirs._pack(sequence):
            mismatches.append((ours, sequence, theirs._pack(sequence)))
    assert mismatches == [], f"seed {SEED}: {len(mismatches)} differ, first {mismatches[0]}"


def test_writer_numbers_like_pyardrones_client() -> None:
    # pyardrone's ATClient.send pre-increments from 0: its first command is number 1.
    rng = random.Random(SEED + 1)
    pairs = [random_pair(rng) for _ in range(300)]
    writer = AtWriter()
    ours = b"".join(writer.pack([ours for ours, _ in pairs]))
    theirs = b"".join(command._pack(i + 1) for i, (_, command) in enumerate(pairs))
    assert ours == theirs
