"""The errors a user sees (each class carries its exit status, which the command line's ``main``
returns after printing ``error: <text>``), and messages of one line."""

EXIT_ERROR, EXIT_USAGE = 1, 2


class MasterError(RuntimeError):
    """A component failed, or the SSP or its parameters are unusable."""

    exit_status = EXIT_ERROR


class UsageError(Exception):
    """The command line asks for something that does not exist or is not allowed."""

    exit_status = EXIT_USAGE


class CommandError(Exception):
    """A command could not do its work: a file could not be read or written, a cluster could not be
    reached or started."""

    exit_status = EXIT_ERROR


def one_line(problem: object, limit: int = 400) -> str:
    """The first non-empty line of ``problem`` (an exception's text), whitespace collapsed, at most
    ``limit`` characters."""
    lines = [" ".join(line.split()) for line in str(problem).splitlines()]
    text = next((line for line in lines if line), type(problem).__name__ if isinstance(problem, BaseException) else "")
    return text if len(text) <= limit else text[:limit - 1] + "…"
