"""The one error type for bad input files and values."""

from __future__ import annotations


class InputError(ValueError):
    """A file or value that cannot be used, with where and why.

    Parameters
    ----------
    source : str
        File name (or another description of the input, e.g. ``"--horizons"``).
    problem : str
        What is wrong, in one line.
    line : int, optional
        1-based line (or record) number, when known.
    """

    def __init__(self, source: str, problem: str, line: int | None = None) -> None:
        self.source = str(source)
        self.problem = problem
        self.line = line
        where = f"{self.source}:{line}" if line is not None else self.source
        super().__init__(f"{where}: {problem}")

    def __reduce__(self):
        # picklable, so an error raised on a worker process (precompute) reaches the caller intact
        return (type(self), (self.source, self.problem, self.line))
