"""The flight runtime (docs/runtime.md): the asyncio side around the pure flight core.

- `flight_loop`: `FlightRuntime`, the 15 Hz tick on absolute deadlines, the pumps and
  mailboxes, the localization worker, the link requests; it steps `flight.core.FlightCore`
  and builds the bus payloads, the log records and the live view from each tick's snapshot;
- `params` and `setup`: the `[runtime]` tables and a flight's whole configuration;
- `flight_log`, `records`, `summary`, `tick_stats`: the flight log and what is read from it.
"""
