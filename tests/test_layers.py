"""The import graph of `groundstation/` and `sim_bridge/` keeps the house's layering.

Read with `ast` from the source files (module-level and function-level imports alike, nothing
imported), the graph must have:
- no import cycle between modules;
- no import from a lower layer of the ground station into a higher one (the table below,
  from ARCHITECTURE.md's "Layers (imports point down only)" and the README's layout); a
  module sits in the layer of the longest prefix in `LAYERS` that names it, and every
  module must be named;
- from `sim_bridge/`, only groundstation's values, pure cores, codecs and the link plumbing
  (the emulator is another program built on the same parts: the datagram endpoint, the
  mailboxes, the loopback pair), never an adapter, the bus, the runtime or a command;
- `sim_bridge` imported by `groundstation` only in `groundstation/commands/fly.py`, inside
  a function (the in-process default is assembled at the entry point, on demand).
"""

from __future__ import annotations

import ast
import functools
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from tests.support.paths import REPO_ROOT

PACKAGES = ("groundstation", "sim_bridge")

# Layer numbers grow upwards: a module may import its own layer and those below it.
VALUES, CORES, FLIGHT_CORE, PORTS, PLUMBING, ADAPTERS, RUNTIME, ENTRY_POINTS = range(8)
LAYER_NAMES = ("values", "pure cores and codecs", "the flight core", "ports",
               "link plumbing", "adapters", "runtime", "entry points")
LAYERS: dict[str, int] = {
    "groundstation": VALUES,  # the package itself: its version
    "groundstation.types": VALUES,
    "groundstation.errors": VALUES,
    "groundstation.config": VALUES,
    "groundstation.localization": CORES,
    "groundstation.planning": CORES,
    "groundstation.control": CORES,
    "groundstation.identification": CORES,  # eq. (1) fitted to an excitation log, and its codec
    "groundstation.scenario": CORES,  # a value, but made of planning's points and parameters
    # The link codecs: bytes <-> values, pure (what the emulator shares with the adapters).
    "groundstation.link.mavlink.codec": CORES,
    "groundstation.link.mavlink.telemetry": CORES,
    "groundstation.link.ardrone.at": CORES,
    "groundstation.link.ardrone.navdata": CORES,
    "groundstation.link.ardrone.options": CORES,
    "groundstation.link.ardrone.pave": CORES,
    "groundstation.link.ardrone.config": CORES,
    "groundstation.link.h264": CORES,
    "groundstation.link.uri": CORES,
    "groundstation.link.ardrone.params": CORES,
    "groundstation.link.ardrone.session": CORES,
    "groundstation.flight": FLIGHT_CORE,
    "groundstation.ports": PORTS,
    # What every adapter (and the emulator) is built on: asyncio, no protocol.
    "groundstation.mailbox": PLUMBING,
    "groundstation.link.datagram": PLUMBING,
    "groundstation.link.tasks": PLUMBING,
    "groundstation.link.waiting": PLUMBING,
    "groundstation.link.stamp_clock": PLUMBING,
    "groundstation.link.counters": PLUMBING,
    "groundstation.link.streams": PLUMBING,
    "groundstation.link.mavlink.signing": PLUMBING,  # the key file both MAVLink ends read
    "groundstation.link.loopback": PLUMBING,  # the in-memory pair the in-process emulator uses
    "groundstation.link.tlog": PLUMBING,  # the .tlog file: the adapter's, and lockstep's
    "groundstation.link": ADAPTERS,
    "groundstation.bus": ADAPTERS,
    "groundstation.runtime": RUNTIME,
    "groundstation.plots": RUNTIME,  # the flight records drawn
    "groundstation.__main__": ENTRY_POINTS,
    "groundstation.cli": ENTRY_POINTS,
    "groundstation.commands": ENTRY_POINTS,
    "groundstation.paper": ENTRY_POINTS,  # `paper`'s figure groups, which run `tune` and `fly`
    "groundstation.view": ENTRY_POINTS,  # the live page: a client of the bus, like `watch`
}
SIM_BRIDGE_MAY_IMPORT = PLUMBING  # groundstation's values, cores, codecs and link plumbing
SIM_BRIDGE_IMPORTER = "groundstation.commands.fly"


@dataclass(frozen=True)
class Import:
    importer: str
    imported: str
    line: int
    in_function: bool


def module_files() -> dict[str, Path]:
    """Every module of the two packages, by dotted name."""
    modules = {}
    for package in PACKAGES:
        for path in sorted((REPO_ROOT / package).rglob("*.py")):
            parts = path.relative_to(REPO_ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _package_of(module: str, path: Path) -> str:
    return module if path.name == "__init__.py" else module.rpartition(".")[0]


def imports_of(module: str, path: Path, modules: dict[str, Path]) -> Iterator[Import]:
    """The project modules `module` imports: `from a import b` names `a.b` when that is a
    module, `a` otherwise; relative imports are resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
    in_function: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            in_function.update(id(inner) for inner in ast.walk(node) if inner is not node)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                package = _package_of(module, path).split(".")
                anchor = ".".join(package[: len(package) - node.level + 1])
                base = f"{anchor}.{base}" if base else anchor
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in modules else base
                       for a in node.names]
        else:
            continue
        for target in dict.fromkeys(targets):
            if target.split(".")[0] in PACKAGES and target != module:
                yield Import(module, target, node.lineno, id(node) in in_function)


@functools.cache  # read once for all the tests below
def import_graph() -> tuple[Import, ...]:
    modules = module_files()
    return tuple(edge for module, path in modules.items()
                 for edge in imports_of(module, path, modules))


def layer_of(module: str) -> int | None:
    """The layer of the longest prefix of `module` in `LAYERS`."""
    parts = module.split(".")
    for end in range(len(parts), 0, -1):
        layer = LAYERS.get(".".join(parts[:end]))
        if layer is not None:
            return layer
    return None


def cycles(edges: Iterable[Import]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    graph: dict[str, set[str]] = {}
    for edge in edges:
        graph.setdefault(edge.importer, set()).add(edge.imported)
        graph.setdefault(edge.imported, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for nxt in sorted(graph[node]):
            if nxt not in index:
                visit(nxt)
                low[node] = min(low[node], low[nxt])
            elif nxt in on_stack:
                low[node] = min(low[node], index[nxt])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _where(edge: Import) -> str:
    return f"{edge.importer} -> {edge.imported} (line {edge.line})"


def test_no_import_cycles() -> None:
    assert cycles(import_graph()) == []


def test_every_groundstation_module_has_a_layer() -> None:
    unplaced = [m for m in module_files() if m.startswith("groundstation")
                and layer_of(m) is None]
    assert unplaced == [], "add them to LAYERS"


def test_groundstation_imports_point_down_only() -> None:
    upward = []
    for edge in import_graph():
        if not (edge.importer.startswith("groundstation")
                and edge.imported.startswith("groundstation")):
            continue
        low, high = layer_of(edge.importer), layer_of(edge.imported)
        if low is not None and high is not None and high > low:
            upward.append(f"{_where(edge)}: {LAYER_NAMES[low]} imports {LAYER_NAMES[high]}")
    assert upward == [], "\n".join(upward)


def test_sim_bridge_imports_no_adapter_bus_runtime_or_command() -> None:
    beyond = []
    for edge in import_graph():
        if edge.importer.startswith("sim_bridge") and edge.imported.startswith("groundstation"):
            layer = layer_of(edge.imported)
            if layer is None or layer > SIM_BRIDGE_MAY_IMPORT:
                name = "no layer" if layer is None else LAYER_NAMES[layer]
                beyond.append(f"{_where(edge)}: {name}")
    assert beyond == [], "\n".join(beyond)


def test_groundstation_imports_sim_bridge_only_where_fly_assembles_it() -> None:
    edges = [e for e in import_graph() if e.importer.startswith("groundstation")
             and e.imported.startswith("sim_bridge")]
    stray = [_where(e) for e in edges
             if e.importer != SIM_BRIDGE_IMPORTER or not e.in_function]
    assert stray == [], "\n".join(stray)
    assert edges, f"{SIM_BRIDGE_IMPORTER} assembles the in-process emulator"
