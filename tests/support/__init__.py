"""Helpers shared by every test folder (and the benches): repository paths, free ports, the
event-loop-blocking guard. Fixtures stay in `tests/conftest.py`; plain helpers live here so
that tests import them by name instead of from a conftest."""
