"""One error type for every user-facing failure: one line, names the bad field."""


class OrniError(Exception):
    """A user-facing error. ``str(err)`` is a single line naming the bad field.

    Entry points catch it, print ``<prog>: error: <message>`` to stderr and
    exit with status 2 -- never a traceback.
    """

    exit_code = 2

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))  # force one line


class ConfigError(OrniError):
    """A configuration file or parameter is missing, malformed or out of range."""
