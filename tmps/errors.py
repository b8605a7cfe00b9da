"""The errors tmps raises on purpose; each carries a one-line message for the user."""


class TmpsError(Exception):
    """Base class: the CLI prints ``str(err)`` as one line and exits non-zero."""


class ConfigError(TmpsError):
    """A scene parameter is unknown, mistyped, out of range or inconsistent."""


class SceneNotFound(TmpsError):
    """The scene named on the command line does not exist."""


class StabilityError(TmpsError):
    """The run went non-finite, left its domain or broke a numerical limit."""


class BackendError(TmpsError):
    """Taichi was initialised twice with different settings, or not at all."""


class OutputError(TmpsError):
    """An output file could not be written (disk full, folder gone or not writable)."""
