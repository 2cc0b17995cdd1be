"""MAVLink over UDP (`mavlink+udp://`).

- `codec`: datagram bytes ⇄ frames, every rejection in one named counter (pure);
- `telemetry`: accepted messages to `Telemetry` and range sweeps, the NED-to-room maps (pure);
- `params`: the link settings and the `mavlink+udp://HOST:PORT?...` URI;
- `adapter`: `MavlinkUdpLink`, the `DroneLink` (heartbeats, COMMAND_LONG/ACK, link loss).

Importing this package imports none of them.
"""
