"""Drone links: wire codecs (pure) and the adapters behind the `DroneLink` port.

- `mavlink_codec`: MAVLink bytes ⇄ project values (frames, counters, axis conventions);
- `mavlink_udp`: the MAVLink-over-UDP adapter (`mavlink+udp://`);
- `mjpeg_reader`: the HTTP MJPEG camera client a MAVLink camera advertises;
- `loopback`: an in-memory link pair with seeded impairments, for tests and simulation;
- `registry`: the explicit URI-scheme registry the entry points fill;
- `latest`: the latest-value mailbox behind every stream; `tlog`: the .tlog writer.

Importing this package imports none of them: pick what you use.
"""
