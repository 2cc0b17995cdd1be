"""R9: default-deny access control on the command keys, through `zenoh_config_file`.

The ground station requires user-password authentication; `operator` may command, `viewer`
may only watch. Every command comes from its own session (the ground station's own session
would skip the rules) and is signed with the operator key, so what refuses the viewer here
is zenoh's access control alone. The plan's figures: 1,000 unauthorised attempts of each
kind, 0 delivered; 1,000 authorised, 1,000 delivered; a wrong password is an error within 2 s.
"""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path

import pytest
import zenoh

from groundstation.bus import credential, schema
from groundstation.bus.settings import BusParams
from groundstation.bus.zenoh_bus import ZenohBus, open_session
from groundstation.errors import ConfigError
from tests.bus.test_schema import GOAL
from tests.bus.zenoh_fixtures import Collector, bus_params, query, signed
from tests.support.ports import free_tcp_port

ATTEMPTS = 1000

ACL = """{
  transport: { auth: { usrpwd: { user: "gs", password: "gs-secret", dictionary_file: %s } } },
  access_control: {
    enabled: true,
    default_permission: "deny",
    rules: [
      { id: "watch", permission: "allow", flows: ["ingress", "egress"],
        messages: ["declare_subscriber", "put"], key_exprs: ["groundstation/*/state"] },
      { id: "command", permission: "allow", flows: ["ingress", "egress"],
        messages: ["query", "declare_queryable", "reply"], key_exprs: ["groundstation/*/cmd/**"] },
    ],
    subjects: [{ id: "everyone", interfaces: ["lo"] },
               { id: "operators", usernames: ["operator"] }],
    policies: [{ rules: ["watch"], subjects: ["everyone"] },
               { rules: ["command"], subjects: ["operators"] }],
  },
}"""


def write_config(directory: Path) -> Path:
    users = directory / "users.txt"
    users.write_text("operator:op-secret\nviewer:view-secret\n")
    config = directory / "groundstation.json5"
    config.write_text(ACL % json.dumps(str(users)))
    return config


def session(port: int, user: str | None, password: str | None) -> zenoh.Session:
    config = zenoh.Config()
    config.insert_json5("mode", '"peer"')
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("listen/endpoints", "[]")
    config.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    if user is not None:
        config.insert_json5("transport/auth/usrpwd", json.dumps({"user": user,
                                                                  "password": password}))
    return zenoh.open(config)


@pytest.mark.realtime
async def test_only_the_operator_commands_and_a_wrong_password_never_connects(
        tmp_path: Path) -> None:
    port = free_tcp_port()
    params = bus_params(port, zenoh_config_file=str(write_config(tmp_path)),
                        command_queue_size=ATTEMPTS, command_rate_hz=1e6,
                        command_burst=ATTEMPTS)  # the rate limit is not what is tested here
    async with ZenohBus(params) as bus:
        inbox = bus.serve_commands("drone1")
        key = schema.command_key("drone1", "goal")
        operator_key = credential.load_or_create_key(credential.default_key_path())
        goal = json.loads(GOAL)
        results: dict[str, tuple[int, int, bool]] = {}
        for who, user, password in [("operator", "operator", "op-secret"),
                                    ("viewer", "viewer", "view-secret"),
                                    ("no credentials", None, None),
                                    ("wrong password", "operator", "guess")]:
            s = await asyncio.to_thread(session, port, user, password)
            try:
                await asyncio.sleep(0.3)
                heard = Collector()
                subscriber = s.declare_subscriber(schema.ALL_STATES, heard)
                await asyncio.sleep(0.2)
                bus.publish(schema.topic_key("drone1", "state"), {"schema": schema.STATE})
                replies = 0
                for _ in range(ATTEMPTS):
                    replies += len(await query(s, key, signed("drone1", "goal", goal,
                                                              key=operator_key)))
                await asyncio.sleep(0.1)
                subscriber.undeclare()  # type: ignore[no-untyped-call]
                results[who] = (replies, heard.count(), bool(s.info.peers_zid()))
            finally:
                s.close()  # type: ignore[no-untyped-call]
        delivered = 0
        while inbox.poll() is not None:
            delivered += 1
    assert results["operator"] == (ATTEMPTS, 1, True)
    assert results["viewer"] == (0, 1, True)  # authenticated: watches, cannot command
    # A failed authentication does not raise in zenoh.open: the peer just never appears.
    assert results["no credentials"] == (0, 0, False)
    assert results["wrong password"] == (0, 0, False)
    assert delivered == ATTEMPTS  # only the operator's commands reached the runtime


@pytest.mark.realtime
async def test_a_wrong_password_is_an_error_within_2_s(tmp_path: Path) -> None:
    """The alarm R9 asks for: zenoh.open does not raise for a refused authentication, so the
    command tool's session (`open_session(fail_fast=True)`) waits for the peer, at most 2 s."""
    port = free_tcp_port()
    params = bus_params(port, zenoh_config_file=str(write_config(tmp_path)))
    guess = tmp_path / "guess.json5"
    guess.write_text(json.dumps({"transport": {"auth": {"usrpwd": {"user": "operator",
                                                                    "password": "guess"}}}}))
    client = BusParams(listen=(), connect=(f"tcp/127.0.0.1:{port}",), mode="client",
                       zenoh_config_file=str(guess))
    async with ZenohBus(params):
        start_s = time.monotonic()
        with pytest.raises(ConfigError, match="cannot open a session"):
            await asyncio.to_thread(open_session, client, fail_fast=True)
        assert time.monotonic() - start_s < 2.0
