"""Error types a user can cause; the CLI prints them as one line and exits 2."""


class CnnpathError(Exception):
    """Base class for user-facing errors (bad input, failed simulation)."""

    def __init__(self, message, file=None, line=None):
        super().__init__(message)
        self.message = message
        self.file = file
        self.line = line

    def __str__(self):
        where = ""
        if self.file is not None:
            where = f"{self.file}:{self.line}: " if self.line else f"{self.file}: "
        return where + self.message


class NetlistError(CnnpathError):
    """The netlist text or data model is malformed."""


class MapError(CnnpathError):
    """An obstacle map cannot be read or used."""


class ChoiceError(CnnpathError, ValueError):
    """An argument outside its fixed choices (a solve's mode or reset): a ValueError too."""


class SimulationError(CnnpathError):
    """The engine failed: singular matrix, no convergence, timestep too small."""


class CnnpathWarning(UserWarning):
    """A choice made for the user that they may want to make themselves (one stderr line)."""
