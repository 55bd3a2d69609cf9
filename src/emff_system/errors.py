"""The master's error."""


class MasterError(RuntimeError):
    """A component failed, or the SSP or its parameters are unusable."""
