"""The ground station's bus: `schema` (the JSON payloads and key names, pure) and
`zenoh_bus` (the `Bus` port on zenoh). docs/zenoh-schema.md describes what is on it."""
