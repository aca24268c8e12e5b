"""Expected errors: bad input named by file and field. The CLI prints them as one line and exits 2."""


class GazeattnError(ValueError):
    """An expected, user-facing error: bad input file, field or option."""


class DataError(GazeattnError):
    """A data file is unreadable or holds a field of the wrong shape, type or value."""

    def __init__(self, path, problem: str):
        self.path = str(path)
        self.problem = problem
        super().__init__(f"{self.path}: {problem}")

    def __reduce__(self):
        return (type(self), (self.path, self.problem))  # picklable across process pools
