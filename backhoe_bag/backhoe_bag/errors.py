"""The bag package's errors."""


class BagError(RuntimeError):
    """A bag that cannot be written or read, with the file (and offset) named."""
