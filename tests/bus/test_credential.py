"""The operator key file and the command signatures (finding 1, R13), without zenoh."""

from __future__ import annotations

import concurrent.futures
import json
import stat
import threading
import time
from pathlib import Path

import pytest

from groundstation.bus import credential
from groundstation.errors import ConfigError

KEY_EXPR = "groundstation/drone1/cmd/abort"
ABORT = {"schema": "groundstation.cmd.abort/1", "request_id": "r1"}


def test_the_key_is_made_once_owner_only_in_the_user_config_folder(
        operator_key_home: Path) -> None:
    path = credential.default_key_path()
    assert path == operator_key_home / "groundstation" / "operator.key"
    key = credential.load_or_create_key(path)
    assert len(key) == credential.KEY_BYTES
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert credential.load_or_create_key(path) == key  # the same key on the next use


def test_a_key_others_can_read_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "operator.key"
    credential.load_or_create_key(path)
    path.chmod(0o644)
    with pytest.raises(ConfigError, match=r"readable by others \(mode 0644\).*chmod 600"):
        credential.load_or_create_key(path)


def test_a_malformed_key_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "operator.key"
    path.write_text("not hex\n")
    path.chmod(0o600)
    with pytest.raises(ConfigError, match="64 hex digits"):
        credential.load_or_create_key(path)


def test_signed_commands_pass_once_and_nothing_else_does(tmp_path: Path) -> None:
    key = credential.load_or_create_key(tmp_path / "operator.key")
    verifier = credential.Verifier(key)
    now = time.time()
    good = json.loads(json.dumps(credential.sign(key, KEY_EXPR, ABORT, unix_time_s=now)))
    assert verifier.problem(KEY_EXPR, good, now) is None
    assert "replayed" in (verifier.problem(KEY_EXPR, good, now + 1) or "")
    other_key = credential.sign(b"x" * 32, KEY_EXPR, ABORT, unix_time_s=now)
    flipped = {**good, "request_id": "r2"}  # the payload changed after signing
    other_key_expr = credential.sign(key, "groundstation/drone2/cmd/abort", ABORT,
                                     unix_time_s=now)
    stale = credential.sign(key, KEY_EXPR, ABORT, unix_time_s=now - 60)
    far_future = credential.sign(key, KEY_EXPR, ABORT, unix_time_s=1e300)
    for body, reason in [(ABORT, "no operator credential"), (other_key, "does not match"),
                         (flipped, "does not match"), (other_key_expr, "does not match"),
                         (stale, "stale"), (far_future, "stale"),
                         ({**ABORT, "auth": "x"}, "must be an object")]:
        assert reason in (verifier.problem(KEY_EXPR, body, now) or "")


def test_programs_starting_at_once_share_one_whole_key(tmp_path: Path) -> None:
    """Two ground stations of one room started together: each reads the key the first one
    wrote, never a half-written file (a temporary file linked in place)."""
    for round_number in range(20):
        path = tmp_path / str(round_number) / "operator.key"
        start = threading.Barrier(8)

        def load(path: Path = path, start: threading.Barrier = start) -> bytes:
            start.wait()
            return credential.load_or_create_key(path)

        with concurrent.futures.ThreadPoolExecutor(8) as pool:
            keys = list(pool.map(lambda _: load(), range(8)))
        assert len(set(keys)) == 1 and len(keys[0]) == credential.KEY_BYTES
        assert sorted(p.name for p in path.parent.iterdir()) == ["operator.key"]
