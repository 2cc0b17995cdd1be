"""The one parser of link-URI queries (`?key=value&...`), for every scheme.

Each scheme declares its keys with their types (`query_fields` reads them off a settings
dataclass: int, float, bool, str and string literals; nested tables are set by their own
fields, or from a config file). A key nobody declared, or a value that is not of its key's
type, is a `ConfigError` naming the key and the URI; the settings' own checks (ranges,
literals) run afterwards, in `config.build`.
"""

from __future__ import annotations

import typing
from collections.abc import Iterable, Mapping
from urllib.parse import parse_qsl

from groundstation.errors import ConfigError

QueryType = type[int] | type[float] | type[bool] | type[str]
QueryFields = Mapping[str, QueryType]

_EXPECTED = {int: "an integer", float: "a number", bool: "true or false"}


def query_fields(cls: type, *, exclude: Iterable[str] = ()) -> dict[str, QueryType]:
    """The fields of dataclass `cls` that a URI can set, with the type of each."""
    left_out = set(exclude)
    found: dict[str, QueryType] = {}
    for name, hint in typing.get_type_hints(cls).items():
        if name in left_out:
            continue
        if hint in (int, float, bool, str):
            found[name] = hint
        elif typing.get_origin(hint) is typing.Literal and all(
                isinstance(arg, str) for arg in typing.get_args(hint)):
            found[name] = str  # build() checks the value is one of the literals
    return found


def query_pairs(query: str) -> dict[str, str]:
    """The raw `key=value` pairs of a URI query (the last of a repeated key wins)."""
    return dict(parse_qsl(query, keep_blank_values=True))


def typed_query(uri: str, pairs: Mapping[str, str], fields: QueryFields, *,
                also_known: Iterable[str] = ()) -> dict[str, object]:
    """`pairs` typed after `fields`; `also_known` are keys the caller has already taken
    (listed in the unknown-key message only)."""
    typed: dict[str, object] = {}
    for key, text in pairs.items():
        kind = fields.get(key)
        if kind is None:
            known = sorted([*fields, *also_known])
            raise ConfigError(f"{uri}: [link URI] unknown key {key!r} (known: {', '.join(known)})")
        typed[key] = _typed(kind, key, text, uri)
    return typed


def _typed(kind: QueryType, key: str, text: str, uri: str) -> object:
    try:
        if kind is bool:
            if text.lower() not in ("true", "false"):
                raise ValueError
            return text.lower() == "true"
        if kind is int:
            return int(text)
        if kind is float:
            return float(text)
    except ValueError:
        raise ConfigError(f"{uri}: [link URI] {key}: expected {_EXPECTED[kind]}, "
                          f"got {text!r}") from None
    return text
