"""Errors that the CLI reports as one line and exit status 2."""


class ExotoolsError(Exception):
    """A user-facing error: bad input, unreadable file, impossible request."""


class ModelError(ExotoolsError):
    """The model parameters are invalid or outside what the device supports."""


def shown(text: str) -> str:
    """A user's text inside a message: as given, or as a Python literal when it holds a
    character that is not printable (a newline would break the message's one line)."""
    return text if text.isprintable() else repr(text)
