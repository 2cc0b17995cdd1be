"""Drone links: a folder per protocol, beside the plumbing every adapter shares.

- `mavlink/`: MAVLink over UDP (`mavlink+udp://`); `ardrone/`: the AR.Drone 2.0 (`ardrone://`);
- `loopback`: an in-memory link pair with seeded impairments, for tests and simulation;
- `registry`: the explicit URI-scheme registry the entry points fill;
- `uri`: the one link-URI query parser (typed keys per scheme, unknown keys refused);
- `datagram`: the one asyncio UDP endpoint every adapter opens;
- `waiting`: deadlines on a `Clock`, waiting for a flight state or for the drone to be heard;
- `tasks`: a link's background tasks, crash-logged and stopped by cancel-and-wait;
- `counters`: the counters every link keeps, under one name and meaning;
- `streams`: the adapters' base: telemetry and range streams, closing on `async with` exit;
- `stamp_clock`: camera capture stamps mapped onto the ground station's clock;
- `mjpeg`: the HTTP MJPEG camera client a MAVLink camera advertises;
- `h264`: H.264 decoding and encoding via PyAV (the AR.Drone's video);
- `tlog`: the .tlog writer.

The latest-value holder behind every stream is `groundstation.mailbox`. Importing this
package imports none of them: pick what you use.
"""
