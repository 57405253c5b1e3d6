"""The one exception type for bad user input (case files, measurements, options)."""

__all__ = ["InputError"]


class InputError(ValueError):
    """Bad input: the message names the file, key or option and the expected form."""
