"""The one exception tree of the project. Every error a user can cause is one of these.

    GroundstationError(Exception)
    ├── ConfigError(ValueError)       a config or scenario file is bad: names file and key
    ├── InputError(ValueError)        bad command-line input, an unreadable image, ...
    └── LinkError(ConnectionError)    the drone link failed
        ├── LinkTimeoutError(TimeoutError)   no answer in time (connect, command ACK)
        └── CommandDeniedError               the vehicle answered, and said no

The command line prints `groundstation: error: <message>` for any of these and exits 2;
anything else is a bug and keeps its traceback.
"""


class GroundstationError(Exception):
    """Base of every error the project raises on purpose."""


class ConfigError(GroundstationError, ValueError):
    """A config or scenario file is malformed; the message names the file, key and problem."""


class InputError(GroundstationError, ValueError):
    """An input given by the user (an image, an argument) cannot be used as it is."""


class LinkError(GroundstationError, ConnectionError):
    """The link to the drone failed."""


class LinkTimeoutError(LinkError, TimeoutError):
    """The drone did not answer within the allowed time."""


class CommandDeniedError(LinkError):
    """The drone answered a command and refused it."""
