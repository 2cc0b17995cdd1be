"""MAVLink 2 signing keys: the 32-byte secret from an owner-only file, and timestamps that
never go back.

A key file holds exactly 32 raw bytes and may be readable by its owner only (as an ssh key);
anything else is an `InputError`. The signing timestamp (10 µs units since 2015-01-01 UTC,
the MAVLink 2 signing clock) is persisted beside the key in `KEY.timestamp`, so a side that
restarts starts from max(now, persisted + 1) even if the wall clock went back. A failure to
persist is logged, never fatal: losing it only weakens the guarantee across a restart.
"""

from __future__ import annotations

import logging
import os
import stat
from dataclasses import dataclass
from pathlib import Path

from groundstation.errors import InputError
from groundstation.link.mavlink.codec import SIGNING_TICKS_PER_S

log = logging.getLogger(__name__)

KEY_BYTES = 32
SIGNING_EPOCH_S = 1420070400.0  # 2015-01-01 00:00:00 UTC


@dataclass(frozen=True, slots=True)
class SigningKey:
    """A loaded secret and the file its timestamps are persisted in."""

    secret: bytes
    path: Path

    @property
    def timestamp_path(self) -> Path:
        return self.path.with_name(self.path.name + ".timestamp")


def load_key(path: str | Path) -> SigningKey:
    """Read a key file; InputError if it is missing, readable by others or not 32 bytes."""
    key_path = Path(path)
    try:
        info = key_path.stat()
        if not stat.S_ISREG(info.st_mode):
            raise InputError(f"signing key {key_path}: not a regular file")
        if info.st_mode & 0o077:
            raise InputError(f"signing key {key_path}: readable by others "
                             f"(mode {stat.S_IMODE(info.st_mode):o}); chmod 600 it")
        secret = key_path.read_bytes()
    except OSError as exc:
        raise InputError(f"signing key {key_path}: {exc.strerror or exc}") from None
    if len(secret) != KEY_BYTES:
        raise InputError(f"signing key {key_path}: {len(secret)} bytes, expected {KEY_BYTES}")
    return SigningKey(secret, key_path)


def ticks(unix_s: float) -> int:
    """A wall-clock time as a signing timestamp."""
    return max(0, round((unix_s - SIGNING_EPOCH_S) * SIGNING_TICKS_PER_S))


def first_timestamp(key: SigningKey, unix_s: float) -> int:
    """The first outgoing timestamp: after both the clock and every persisted one (saved)."""
    try:
        persisted = int(key.timestamp_path.read_text(encoding="ascii"))
    except (OSError, ValueError):
        persisted = -1  # first use, or unreadable: the clock alone
    start = max(ticks(unix_s), persisted + 1)
    save_timestamp(key, start)
    return start


def save_timestamp(key: SigningKey, timestamp: int) -> None:
    """Persist the last used timestamp (atomically, owner-only); a failure is only logged."""
    target = key.timestamp_path
    temp = target.with_name(f"{target.name}.{os.getpid()}.tmp")
    try:
        fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        with os.fdopen(fd, "w", encoding="ascii") as out:
            out.write(str(timestamp))
        os.replace(temp, target)
    except OSError as exc:
        log.warning("signing timestamp not saved to %s: %s", target, exc.strerror or exc)
