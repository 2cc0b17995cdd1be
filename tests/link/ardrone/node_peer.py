"""Runs the npm `ar-drone` package (pinned in tests/link/ardrone/node) as an independent peer.

`.ci/run` installs it with `npm ci --prefix tests/link/ardrone/node`; its own test fixtures
(navdata.bin, pave.bin, pave-68.bin) ship in the npm tarball.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

NODE_DIR = Path(__file__).resolve().parent / "node"
AR_DRONE_DIR = NODE_DIR / "node_modules" / "ar-drone"
FIXTURES_DIR = AR_DRONE_DIR / "test" / "fixtures"


def _require_peer() -> str:
    node = shutil.which("node")
    if node is None:
        pytest.fail("node is not on PATH: the AR.Drone peer tests need Node.js")
    if not AR_DRONE_DIR.is_dir():
        pytest.fail(f"npm ar-drone missing: run `npm ci --prefix {NODE_DIR}`")
    return node


def fixture_bytes(name: str) -> bytes:
    """One of the npm package's own test fixtures."""
    _require_peer()
    return (FIXTURES_DIR / name).read_bytes()


def fixture_path(name: str) -> Path:
    _require_peer()
    return FIXTURES_DIR / name


def run_node(script: str, *args: str, stdin: object = None) -> Any:
    """Run tests/link/ardrone/node/<script> and return the JSON it prints."""
    node = _require_peer()
    completed = subprocess.run(
        [node, "--no-deprecation", str(NODE_DIR / script), *args],
        input="" if stdin is None else json.dumps(stdin),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert completed.returncode == 0, f"{script} failed: {completed.stderr}"
    return json.loads(completed.stdout)
