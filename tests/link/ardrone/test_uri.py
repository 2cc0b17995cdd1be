"""`ardrone://` URIs, the `[ardrone]` table and the limits: what they accept and refuse."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.errors import ConfigError, InputError
from groundstation.link.ardrone.adapter import ArdroneUdpLink
from groundstation.link.ardrone.at import Config
from groundstation.link.ardrone.config import ArdroneLimits, limit_configs, with_config
from groundstation.link.ardrone.params import ArdroneParams, load_ardrone_params, parse_uri
from groundstation.link.ardrone.session import connect_configs, navdata_configs
from tests.support.paths import CONFIGS


def test_the_defaults_are_the_drones_own_ports() -> None:
    host, params = parse_uri("ardrone://127.0.0.2")
    assert host == "127.0.0.2" and params == ArdroneParams()
    assert (params.at_udp_port, params.navdata_udp_port, params.video_tcp_port) == (
        5556, 5554, 5555)


def test_a_port_base_moves_all_three_and_a_port_overrides_one() -> None:
    _, params = parse_uri("ardrone://127.0.0.1?port_base=20000&video_port=31000")
    assert (params.at_udp_port, params.navdata_udp_port, params.video_tcp_port) == (
        20006, 20004, 31000)


def test_the_limits_are_set_by_their_own_names() -> None:
    _, params = parse_uri("ardrone://127.0.0.1?euler_angle_max_rad=0.3&outdoor=true"
                          "&altitude_max_mm=5000&command_timeout_s=0.25")
    assert params.limits == ArdroneLimits(euler_angle_max_rad=0.3, outdoor=True,
                                          altitude_max_mm=5000)
    assert params.command_timeout_s == 0.25


@pytest.mark.parametrize(("uri", "error", "message"), [
    ("ardrone://", InputError, "give the drone's address"),
    ("ardrone://127.0.0.2:5556", InputError, "port_base"),
    ("mavlink+udp://127.0.0.1", InputError, "not an ardrone://"),
    ("ardrone://h?keepalive_rate_hz=fast", ConfigError, "keepalive_rate_hz: expected a number"),
    ("ardrone://h?outdoor=yes", ConfigError, "outdoor: expected true or false"),
    ("ardrone://h?speed=3", ConfigError, "unknown key 'speed'"),
    ("ardrone://h?euler_angle_max_rad=0.9", ConfigError, r"euler_angle_max_rad: must be in"),
    ("ardrone://h?video_channel=2", ConfigError, "video_channel: must be 0"),
    ("ardrone://h?keepalive_rate_hz=0.2", ConfigError, "at least 1 Hz"),
])
def test_bad_uris_say_what_is_wrong(uri: str, error: type[Exception], message: str) -> None:
    with pytest.raises(error, match=message):
        ArdroneUdpLink.from_uri(uri)


def test_the_shipped_table_holds_exactly_the_defaults() -> None:
    assert load_ardrone_params(CONFIGS / "links" / "ardrone.toml") == ArdroneParams()


def test_a_config_file_is_layered_under_the_uri(tmp_path: Path) -> None:
    path = tmp_path / "lab.toml"
    path.write_text("[ardrone]\nconnect_timeout_s = 9.0\n[ardrone.limits]\n"
                    "control_yaw_radps = 3.0\n", encoding="utf-8")
    _, params = parse_uri(f"ardrone://127.0.0.7?config={path}&connect_timeout_s=4")
    assert params.connect_timeout_s == 4.0 and params.limits.control_yaw_radps == 3.0
    path.write_text("[ardrone.limits]\ncontrol_yaw_radps = 9.0\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"lab.toml: \[ardrone.limits\] control_yaw_radps"):
        parse_uri(f"ardrone://127.0.0.7?config={path}")


def test_connect_configures_demo_navdata_with_the_time_then_the_camera_and_limits() -> None:
    _, params = parse_uri("ardrone://127.0.0.1?video_channel=0")
    keys = [c.key for c in connect_configs(params)]
    assert keys[:3] == ["general:navdata_demo", "general:navdata_options", "video:video_channel"]
    assert keys[3:5] == ["control:outdoor", "control:flight_without_shell"]  # before limits
    assert navdata_configs()[1] == Config("general:navdata_options", "3")  # demo | time


def test_the_emulator_reads_back_what_the_ground_station_sends() -> None:
    limits = ArdroneLimits(euler_angle_max_rad=0.3, control_vz_max_mmps=1200.0,
                           control_yaw_radps=3.0, altitude_max_mm=8000, outdoor=True,
                           flight_without_shell=True)
    read = ArdroneLimits()
    for item in limit_configs(limits):
        changed = with_config(read, item.key, item.value)
        assert changed is not None
        read = changed
    assert read == limits
    assert with_config(read, "control:control_vz_max", "5000") is None  # out of range
    assert with_config(read, "control:outdoor", "true") is None  # the firmware's TRUE only
    assert with_config(read, "leds:leds_anim", "3,1,2") is read  # not a limit
