"""User-facing errors: each is one line, and the CLI exits with status 2 on any of them.

Layer: foundation, its bottom (just above ``kernels``): imports nothing. Used everywhere above
it.
"""


class ManipctlError(Exception):
    """An error caused by the user's input, reported as one line (no traceback)."""


class ConfigError(ManipctlError):
    """Invalid scenario or command-line configuration."""


class ModelError(ManipctlError):
    """A robot description (URDF) that manipctl cannot use."""
