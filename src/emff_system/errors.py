"""The command line's errors (each class carries its exit status, which the command line's ``main``
returns after printing ``error: <text>``; the master's :class:`cosim.errors.MasterError` carries
:data:`EXIT_ERROR` too)."""

EXIT_ERROR, EXIT_USAGE = 1, 2


class UsageError(Exception):
    """The command line asks for something that does not exist or is not allowed."""

    exit_status = EXIT_USAGE


class CommandError(Exception):
    """A command could not do its work: a file could not be read or written, a cluster could not be
    reached or started."""

    exit_status = EXIT_ERROR
