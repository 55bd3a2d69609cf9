"""The master's error, and messages of one line."""


class MasterError(RuntimeError):
    """A component failed, or the SSP or its parameters are unusable. A command line exits with
    ``exit_status`` after printing it."""

    exit_status = 1


def one_line(problem: object, limit: int = 400) -> str:
    """The first non-empty line of ``problem`` (an exception's text), whitespace collapsed, at most
    ``limit`` characters."""
    lines = [" ".join(line.split()) for line in str(problem).splitlines()]
    text = next((line for line in lines if line), type(problem).__name__ if isinstance(problem, BaseException) else "")
    return text if len(text) <= limit else text[:limit - 1] + "…"
