"""Typed errors. The CLI turns every ``BrdfzError`` into a one-line message and exit status 1."""


class BrdfzError(Exception):
    """Base class of every error brdfz reports to users."""

    def __init__(self, message: str, path: str | None = None):
        self.path = path
        self.message = message
        super().__init__(f"{path}: {message}" if path else message)


class FormatError(BrdfzError):
    """The input does not follow its format (truncated, wrong size, corrupt, hostile header)."""


class UnsupportedError(BrdfzError):
    """The input is well formed but uses a feature brdfz does not handle (anisotropic, spectral...)."""


class ModelError(BrdfzError):
    """The model needed to decode/encode is missing or does not match the archive."""


class OutputExistsError(BrdfzError):
    """The output exists and overwriting was not requested."""
