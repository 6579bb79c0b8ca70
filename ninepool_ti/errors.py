"""Errors a user can cause. The CLI prints them in one line and exits with status 2."""

import numpy as np

SHOWN_CHARS = 60  # a value or name quoted in a message is cut to this many characters


def is_whole(x) -> bool:
    """A whole number as the API takes one: a Python or numpy integer, not a bool."""
    return isinstance(x, (int, np.integer)) and not isinstance(x, (bool, np.bool_))


def brief(value) -> str:
    """``value`` as a message quotes it: repr (one line, escapes shown), cut to SHOWN_CHARS;
    containers by their kind, never their (possibly huge or deeply nested) content."""
    if isinstance(value, dict):
        return f"an object of {len(value)} key(s)"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item(s)"
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**SHOWN_CHARS:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    text = "null" if value is None else repr(value)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


def names(keys, shown: int = 5) -> str:
    """Keys as a message lists them: the first ``shown`` (sorted), each cut by ``brief``."""
    keys = sorted(keys, key=str)
    out = ", ".join(brief(k) for k in keys[:shown])
    return out + (f" and {len(keys) - shown} more" if len(keys) > shown else "")


class NinepoolError(Exception):
    """Base class for every error caused by user input or configuration."""


class InputError(NinepoolError):
    """A shot, state or file that cannot be simulated as given (says which file, shot and
    field where known)."""

    def __init__(self, message: str, shot_id=None, field=None, source=None):
        self.message = message
        self.shot_id = shot_id
        self.field = field
        self.source = source
        where = []
        if source is not None:
            where.append(str(source))
        if shot_id is not None:
            where.append(f"shot {brief(shot_id)}")
        if field is not None:
            kind = "option" if str(field).startswith("--") else "field"
            where.append(f"{kind} {brief(field)}")
        prefix = (", ".join(where) + ": ") if where else ""
        super().__init__(prefix + message)

    def in_file(self, path) -> "InputError":
        """The same error, naming the file ``path`` it came from (unless it names one)."""
        if self.source is not None:
            return self
        return InputError(self.message, self.shot_id, self.field, path)


class ConfigError(NinepoolError):
    """A configuration file or option that is unknown, mistyped or out of range."""
