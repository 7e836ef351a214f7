"""Errors that the CLI reports as one line and exit status 2."""


class ExotoolsError(Exception):
    """A user-facing error: bad input, unreadable file, impossible request."""


class ModelError(ExotoolsError):
    """The model parameters are invalid or outside what the device supports."""
