"""Drone links: wire codecs (pure) and the adapters behind the `DroneLink` port.

- `mavlink_codec`: MAVLink bytes ⇄ project values (frames, counters, axis conventions);
- `mavlink_udp`: the MAVLink-over-UDP adapter (`mavlink+udp://`);
- `mjpeg_reader`: the HTTP MJPEG camera client a MAVLink camera advertises;
- `ardrone_at`, `ardrone_navdata`, `ardrone_pave`, `ardrone_options`, `ardrone_config`,
  `h264`: the AR.Drone 2.0 codecs (AT commands, navdata, PaVE video, H.264 via PyAV);
- `ardrone_udp` (with `ardrone_video`): the AR.Drone 2.0 adapter (`ardrone://`);
- `loopback`: an in-memory link pair with seeded impairments, for tests and simulation;
- `registry`: the explicit URI-scheme registry the entry points fill;
- `latest`: the latest-value mailbox behind every stream; `tlog`: the .tlog writer.

Importing this package imports none of them: pick what you use.
"""
