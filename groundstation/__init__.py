"""groundstation: fly a low-cost quadrotor through a room of known and unknown obstacles.

Layers (imports point down only): values (`types`, `errors`, `config`), pure cores
(`localization`, `planning`, `control`, link codecs), ports, adapters, runtime, entry points
(`cli`). See ARCHITECTURE in the README.
"""

__version__ = "0.1.0"
