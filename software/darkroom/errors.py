"""User-facing errors: the CLI prints these as one line (no traceback)."""


class DarkRoomError(Exception):
    """Base class of errors caused by user input (files, options)."""


class ConfigError(DarkRoomError):
    """A configuration file is unreadable or has a bad field; names the file and field."""

    def __init__(self, path, field, problem):
        self.path, self.field, self.problem = str(path), field, problem
        where = f"{self.path}: field {field!r}" if field else self.path
        super().__init__(f"{where}: {problem}")
