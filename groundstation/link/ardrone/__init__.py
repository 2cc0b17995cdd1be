"""The AR.Drone 2.0 over UDP and TCP (`ardrone://`).

- `at`: AT commands: values, encoder, datagram packing (pure);
- `navdata`: navdata packets, their decoder and the CONFIG handshake (pure);
- `options`: navdata options: the time and the emulator's range sweep (pure);
- `pave`: PaVE video framing (pure);
- `config`: the drone's ports, camera channels and flight limits as CONFIG keys (pure);
- `session`: the session rules: CONFIG rounds, the motion hold, take-off, telemetry (pure);
- `params`: the link settings, their `[ardrone]` TOML table and the `ardrone://HOST` URI;
- `video`: the PaVE/H.264 reader on the video TCP port;
- `adapter`: `ArdroneUdpLink`, the `DroneLink` (keep-alive, wake-up, watchdog, sockets).

Importing this package imports none of them.
"""
