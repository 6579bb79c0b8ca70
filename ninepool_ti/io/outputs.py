"""Output files, written whole or not at all.

One rule for every command: an output is checked before any work starts (its suffix, that it
is not a directory, that its folder exists or can be made), then written to a temporary file
beside it; when every output of the command is written, they are renamed into place together,
with SIGINT held off between the renames, so a command leaves all of its outputs or none.
Missing parent folders are made, and removed again when the command fails. Files get the
permissions the umask gives (mkstemp's own 0600 would hide them from other users).
"""

from __future__ import annotations

import json
import os
import signal
import tempfile
import textwrap
import threading
from contextlib import contextmanager

from ninepool_ti.errors import InputError, NinepoolError


def check_output(path: str, option: str, suffixes=()) -> str:
    """Refuse ``path`` (given as ``option``) unless it can be written: the suffix is one of
    ``suffixes`` (when given), it is not a folder, and its nearest existing ancestor is a
    writable folder (a file is made there and removed at once). Returns ``path``."""
    if not path:
        raise InputError("needs a file name", field=option)
    suffix = os.path.splitext(path)[1].lower()
    if suffixes and suffix not in suffixes:
        raise InputError(
            f"must end in {' or '.join(suffixes)}, not {path!r}",
            field=option,
        )
    if os.path.isdir(path):
        raise InputError(f"{path!r} is a folder; give a file name", field=option)
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.exists(parent):
        parent = os.path.dirname(parent)
    if not os.path.isdir(parent):
        raise InputError(f"cannot make a folder for {path!r}: {parent!r} is a file", field=option)
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(f"cannot write {path!r}: {parent!r} is not writable", field=option)
    # os.access answers yes to root for folders no one can write in (/proc, a read-only
    # mount): a file made and removed there says for sure, before the work.
    try:
        fd, probe = tempfile.mkstemp(dir=parent, prefix=".ninepool-probe.")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise InputError(
            f"cannot write {path!r}: {parent!r} takes no files ({e.strerror})", field=option
        ) from None
    return path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextmanager
def _sigint_held():
    """Run the block with SIGINT deferred to its end (main thread only: signals are not
    delivered to other threads)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    old = signal.signal(signal.SIGINT, lambda sig, frame: caught.append(sig))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
    if caught:
        raise KeyboardInterrupt


class Outputs:
    """A command's outputs, committed together::

        with Outputs() as out:
            write_json(out.path("a.json"), doc)
            plot(out.path("a.png"))

    ``path(target)`` makes the target's missing folders and returns a temporary file beside
    it with the same suffix (for writers that pick the format by suffix). Leaving the block
    normally renames every temporary file onto its target; leaving it by an exception (or
    Ctrl-C) removes them and the folders made, and re-raises; an OSError becomes one line.
    """

    def __init__(self):
        self._tmp = []  # [(temporary path, target)]
        self._made = []  # folders made, outermost first

    def path(self, target: str) -> str:
        target = os.fspath(target)
        folder = os.path.dirname(os.path.abspath(target))
        missing = []
        while not os.path.isdir(folder):
            missing.append(folder)
            folder = os.path.dirname(folder)
        for d in reversed(missing):
            os.mkdir(d)
            self._made.append(d)
        base = os.path.basename(target)
        try:
            fd, tmp = tempfile.mkstemp(
                dir=os.path.dirname(os.path.abspath(target)),
                prefix=f".{base[:100]}.",
                suffix=".tmp" + os.path.splitext(base)[1],
            )
        except OSError as e:  # said of the user's file, not of the temporary one
            raise NinepoolError(f"could not write {target!r}: {e.strerror}") from None
        os.close(fd)
        self._tmp.append((tmp, target))
        return tmp

    def __enter__(self):
        return self

    def __exit__(self, kind, err, tb):
        if kind is None:
            try:
                self._commit()
                return False
            except BaseException:
                self._abort()
                raise
        targets = self._targets()
        names = list(self._tmp)
        self._abort()
        if isinstance(err, OSError):
            why = self._users_names(err.strerror or str(err), names)
            raise NinepoolError(f"could not write {targets}: {why}") from None
        if isinstance(err, NinepoolError) and any(tmp in str(err) for tmp, _ in names):
            raise NinepoolError(self._users_names(str(err), names)) from None
        return False

    @staticmethod
    def _users_names(message: str, names) -> str:
        """``message`` with each temporary file's path replaced by its target's."""
        for tmp, target in names:
            message = message.replace(tmp, target)
        return message

    def _targets(self) -> str:
        return ", ".join(t for _, t in self._tmp) or "the output"

    def _commit(self):
        mode = 0o666 & ~_umask()
        for tmp, _ in self._tmp:
            os.chmod(tmp, mode)
        with _sigint_held():
            for tmp, target in self._tmp:
                os.replace(tmp, target)
            self._tmp, self._made = [], []

    def _abort(self):
        for tmp, _ in self._tmp:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        self._tmp = []
        for d in reversed(self._made):
            try:
                os.rmdir(d)
            except OSError:  # not empty: something else wrote there meanwhile
                break
        self._made = []


def write_json(path: str, obj) -> None:
    """``obj`` as indented JSON (NaN refused: it is not JSON)."""
    with open(path, "w") as f:
        json.dump(obj, f, indent=1, allow_nan=False)


def write_json_atomic(path: str, obj) -> None:
    """``obj`` as JSON at ``path``, whole or not at all (folders made as needed)."""
    with Outputs() as out:
        write_json(out.path(path), obj)


def write_json_stream(f, head: dict, key: str, items) -> int:
    """Write ``{**head, key: [items...]}`` to the open file ``f`` one item at a time, as
    ``json.dump(..., indent=1)`` would lay it out (``head`` holds scalars), so a long list
    never sits in memory whole. Returns the number of items."""
    f.write("{\n")
    for k, v in head.items():
        f.write(f" {json.dumps(k)}: {json.dumps(v, allow_nan=False)},\n")
    f.write(f" {json.dumps(key)}: [")
    n = 0
    for item in items:
        text = json.dumps(item, indent=1, allow_nan=False)
        f.write(("," if n else "") + "\n" + textwrap.indent(text, "  "))
        n += 1
    f.write("\n ]\n}" if n else "]\n}")
    return n
