"""
Crash-safe writes: a file or a whole directory appears complete or not at all.

Every writer of lowthrust_core goes through here (docs/files.md, "Crash safety"):

- `open_atomic(path)`: a stream on a temporary file in the same directory; when the block
  ends without an exception the data is flushed to disk (fsync) and the file renamed over
  `path` (POSIX rename is atomic: a reader sees the old file or the new one, never a part).
  On an exception the temporary file is removed.
- `replace_directory(directory, fill)`: `fill(staging)` writes the files into a temporary
  sibling directory, which is synced and renamed into place. An existing directory is first
  renamed aside (`.NAME.old-*`) and removed after the new one is in place, so at every
  instant `directory` is either the previous complete directory, absent, or the new
  complete one. A crash between the two renames leaves `directory` absent and the previous
  one aside: `restore_directory` renames it back (the reader calls it), and the next
  `replace_directory` removes leftovers of both kinds.
- `cut_partial_line(path)`: truncate an appended file after its last newline, so a line
  cut short by a crash is dropped before more lines are appended after it.
"""

import contextlib
import os
import pathlib
import shutil
import tempfile

FILE_MODE = 0o644
"""Permissions of the files written (mkstemp alone would leave them private, 0o600)."""
DIRECTORY_MODE = 0o755
"""Permissions of the directories written (mkdtemp alone would leave them private)."""
STAGING_TAG = '.new-'
"""Infix of a directory being written: `.NAME.new-XXXX` beside NAME."""
ASIDE_TAG = '.old-'
"""Infix of a previous directory renamed aside: `.NAME.old-XXXX` beside NAME."""


def fsync_directory(directory):
    """Flush a directory's entries (renames, new files) to disk."""
    descriptor = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)


@contextlib.contextmanager
def open_atomic(path, mode='w', **open_args):
    """
    Open a temporary file that replaces `path` when the block ends without an exception.

    :param path: the file to write.
    :param mode: 'w' (text, UTF-8 unless `encoding` is given) or 'wb'.
    :param open_args: further arguments of `open` (for example newline='').
    :return: a context manager giving the open stream.
    """
    path = pathlib.Path(path)
    if 'b' not in mode:
        open_args.setdefault('encoding', 'utf-8')
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f'.{path.name}.',
                                         suffix='.tmp')
    try:
        with os.fdopen(handle, mode, **open_args) as stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, FILE_MODE)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def write_atomic(path, text):
    """Write text (UTF-8) to path through `open_atomic`."""
    with open_atomic(path) as stream:
        stream.write(text)


def _siblings(directory, tag):
    return sorted(directory.parent.glob(f'.{directory.name}{tag}*'))


def restore_directory(directory):
    """
    Put back a previous directory left aside by a `replace_directory` that was killed.

    :return: True when `directory` was absent and a directory aside was renamed back.
    """
    directory = pathlib.Path(directory)
    if directory.exists():
        return False
    aside = [path for path in _siblings(directory, ASIDE_TAG) if path.is_dir()]
    if not aside:
        return False
    os.rename(aside[-1], directory)
    fsync_directory(directory.parent)
    return True


def replace_directory(directory, fill):
    """
    Write a directory through a temporary sibling and renames (see the module docstring).

    :param directory: the directory to write (its parent is created if needed).
    :param fill: callable(staging: pathlib.Path) writing the files into `staging`.
    :return: `directory` as a pathlib.Path.
    """
    directory = pathlib.Path(directory).absolute()
    directory.parent.mkdir(parents=True, exist_ok=True)
    restore_directory(directory)
    for leftover in _siblings(directory, STAGING_TAG) + _siblings(directory, ASIDE_TAG):
        shutil.rmtree(leftover, ignore_errors=True)
    staging = pathlib.Path(tempfile.mkdtemp(dir=directory.parent,
                                            prefix=f'.{directory.name}{STAGING_TAG}'))
    try:
        fill(staging)
        os.chmod(staging, DIRECTORY_MODE)
        fsync_directory(staging)
        aside = None
        if directory.exists():
            aside = pathlib.Path(tempfile.mkdtemp(dir=directory.parent,
                                                  prefix=f'.{directory.name}{ASIDE_TAG}'))
            os.rename(directory, aside)  # rename(2) replaces an empty directory
        os.rename(staging, directory)
        fsync_directory(directory.parent)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        restore_directory(directory)  # when it failed between the two renames
        raise
    if aside is not None:
        shutil.rmtree(aside, ignore_errors=True)
    return directory


def cut_partial_line(path):
    """
    Truncate a file after its last newline (drop a last line cut short by a crash).

    :return: the number of bytes dropped (0 when the file ends with a newline or is absent).
    """
    path = pathlib.Path(path)
    if not path.exists():
        return 0
    with open(path, 'rb+') as stream:
        data = stream.read()
        keep = data.rfind(b'\n') + 1
        if keep == len(data):
            return 0
        stream.truncate(keep)
    return len(data) - keep
