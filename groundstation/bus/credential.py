"""The operator's credential: a secret key file, and HMAC-SHA256 signatures of commands.

The key never travels: each command carries `"auth": {"time_ms", "nonce", "hmac_sha256"}`,
the HMAC of the key expression, the canonical payload (the JSON object without `auth`, keys
sorted, no spaces), the timestamp and the nonce. The ground station refuses a command whose
signature does not match, whose timestamp is more than `MAX_AGE_S` away from its clock, or
whose nonce it has already seen within that window, so a recorded command cannot be
replayed. docs/zenoh-schema.md describes the fields.

The key file is created on first use (by the ground station or by `groundstation cmd`) in
`$XDG_CONFIG_HOME/groundstation/` (else `~/.config/groundstation/`): a 0700 folder, a 0600
file of 64 hex digits. A key file that others may read is refused.
"""

from __future__ import annotations

import contextlib
import hashlib
import hmac
import json
import os
import secrets
import stat
import tempfile
import threading
from pathlib import Path

from groundstation.errors import ConfigError
from groundstation.ports import JsonObject

KEY_FILE_NAME = "operator.key"
KEY_BYTES = 32
MAX_AGE_S = 30.0  # a command older (or newer) than this by the ground station's clock is stale
MAX_NONCES = 100_000  # nonces remembered within MAX_AGE_S; beyond this, commands are refused
NONCE_HEX_CHARS = 32
AUTH_FIELDS = frozenset({"time_ms", "nonce", "hmac_sha256"})


def default_key_path() -> Path:
    """`$XDG_CONFIG_HOME/groundstation/operator.key`, else under `~/.config`."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "groundstation" / KEY_FILE_NAME


def key_path(configured: str) -> Path:
    """The key file a `[runtime.zenoh] operator_key_file` names ("" for the default)."""
    return Path(configured).expanduser() if configured else default_key_path()


def load_or_create_key(path: Path) -> bytes:
    """The operator key in `path`, created (0600, folder 0700) when there is none."""
    if not path.exists():
        _create_key(path)
    try:
        info = path.stat()
        if info.st_mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise ConfigError(f"{path}: the operator key is readable by others (mode "
                              f"{stat.S_IMODE(info.st_mode):04o}): run `chmod 600 {path}`")
        if info.st_uid != os.getuid():
            raise ConfigError(f"{path}: the operator key belongs to another user")
        text = path.read_text(encoding="ascii").strip()
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the operator key: {exc}") from None
    try:
        key = bytes.fromhex(text)
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise ConfigError(f"{path}: the operator key must be {2 * KEY_BYTES} hex digits")
    return key


def _create_key(path: Path) -> None:
    # Written whole under a temporary name (0600), then linked to `path`: a program starting
    # at the same time (two ground stations of one room) never reads it half-written, and
    # the link fails when the name exists, so two creators cannot hold different keys.
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        fd, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
        try:
            with os.fdopen(fd, "w", encoding="ascii") as out:
                out.write(secrets.token_hex(KEY_BYTES) + "\n")
            with contextlib.suppress(FileExistsError):
                os.link(temporary, path)
        finally:
            os.unlink(temporary)
    except OSError as exc:
        raise ConfigError(f"{path}: cannot create the operator key: {exc}") from None


def canonical(body: JsonObject) -> bytes:
    """The bytes a signature covers: the object without `auth`, sorted keys, no spaces."""
    return json.dumps({k: v for k, v in body.items() if k != "auth"}, sort_keys=True,
                      separators=(",", ":"), allow_nan=False).encode()


def _mac(key: bytes, key_expr: str, body: JsonObject, time_ms: int, nonce: str) -> str:
    message = b"\n".join((key_expr.encode(), canonical(body), str(time_ms).encode(),
                          nonce.encode()))
    return hmac.new(key, message, hashlib.sha256).hexdigest()


def sign(key: bytes, key_expr: str, body: JsonObject, *, unix_time_s: float) -> JsonObject:
    """`body` with its `auth` field, for a query on `key_expr`."""
    time_ms = round(unix_time_s * 1000)
    nonce = secrets.token_hex(NONCE_HEX_CHARS // 2)
    auth = {"time_ms": time_ms, "nonce": nonce,
            "hmac_sha256": _mac(key, key_expr, body, time_ms, nonce)}
    return {**body, "auth": auth}


class Verifier:
    """Checks signed commands; remembers their nonces for `MAX_AGE_S`. Thread-safe: zenoh
    calls it on its own threads."""

    def __init__(self, key: bytes) -> None:
        self._key = key
        self._seen: dict[str, float] = {}  # nonce -> unix time it was seen, oldest first
        self._lock = threading.Lock()

    def problem(self, key_expr: str, body: JsonObject, unix_time_s: float) -> str | None:
        """Why `body` is not a fresh command signed with the operator key, or None."""
        auth = body.get("auth")
        if auth is None:
            return ("no operator credential: sign the command with the operator key "
                    "(`groundstation cmd`, docs/zenoh-schema.md)")
        if not isinstance(auth, dict) or set(auth) != AUTH_FIELDS:
            return f"'auth' must be an object with {', '.join(sorted(AUTH_FIELDS))}"
        time_ms, nonce, mac = auth["time_ms"], auth["nonce"], auth["hmac_sha256"]
        if (isinstance(time_ms, bool) or not isinstance(time_ms, int)
                or not isinstance(nonce, str) or len(nonce) != NONCE_HEX_CHARS
                or not isinstance(mac, str)):
            return "'auth' has a malformed time_ms, nonce or hmac_sha256"
        if not hmac.compare_digest(mac, _mac(self._key, key_expr, body, time_ms, nonce)):
            return "bad operator credential: the signature does not match"
        # In integer ms: a huge time_ms is merely stale, never an overflow.
        if abs(time_ms - round(unix_time_s * 1000)) > MAX_AGE_S * 1000:
            return (f"stale command: signed more than {MAX_AGE_S:g} s away from the ground "
                    "station's clock")
        with self._lock:
            self._forget_before(unix_time_s - MAX_AGE_S)
            if nonce in self._seen:
                return "replayed command: this nonce was already used"
            if len(self._seen) >= MAX_NONCES:
                return "too many commands in the replay window"
            self._seen[nonce] = unix_time_s
        return None

    def _forget_before(self, oldest_s: float) -> None:
        while self._seen:
            nonce, seen_s = next(iter(self._seen.items()))
            if seen_s >= oldest_s:
                return
            del self._seen[nonce]
