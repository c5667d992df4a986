"""Writing output files: atomically, with the umask's permissions, into folders that exist."""
from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from .errors import InputError


def output_path(path: str | os.PathLike, name: str = "output") -> Path:
    """``path`` as a Path whose folder exists; a missing folder is an error, not a silent mkdir."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{name} = {str(path)!r}: is a folder, expected a file path")
    parent = path.parent
    if not parent.is_dir():
        raise InputError(f"{name} = {str(path)!r}: the folder {str(parent)!r} does not exist")
    return path


def writable_path(path: str | os.PathLike, name: str = "output") -> Path:
    """An output file path that can be written, checked before any long work and nothing created:
    its folder exists (a missing folder is an error, not a silent mkdir) and takes a new file."""
    if not str(path):
        raise InputError(f"{name} = {str(path)!r}: must be a file path")
    parent = Path(path).parent
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{name} = {str(path)!r}: {str(parent)!r} is a file, not a folder")
    target = output_path(path, name)
    _probe(parent, name, path)
    return target


def writable_folder(path: str | os.PathLike, name: str = "output") -> Path:
    """An output folder that exists or is created in an existing folder, and takes a new file;
    checked before any long work, nothing created."""
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{name} = {str(path)!r}: is a file, expected a folder")
    parent = folder if folder.is_dir() else folder.absolute().parent
    if not parent.is_dir():
        raise InputError(f"{name} = {str(path)!r}: the folder {str(parent)!r} does not exist")
    _probe(parent, name, path)
    return folder


def _probe(folder: Path, name: str, path) -> None:
    """A file can be created (and is removed again) in ``folder``; a read-only or virtual one (/proc)
    is an error now, not after minutes of work."""
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".flatbeam.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{name} = {str(path)!r}: cannot write in {str(folder)!r} ({exc.strerror or exc})") from None


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)  # also through links and other spellings
        return a.resolve() == b.resolve()
    except OSError:
        return False


def distinct_outputs(outputs: Mapping[str, str | os.PathLike | None],
                     inputs: Mapping[str, str | os.PathLike | None]) -> None:
    """No output path of a command is one of its inputs (a --csv over its --config) or another
    of its outputs: refused before anything runs, so no input is overwritten."""
    given_out = [(n, Path(p)) for n, p in outputs.items() if p]
    given_in = [(n, Path(p)) for n, p in inputs.items() if p]
    for i, (name, path) in enumerate(given_out):
        for other, source in given_in:
            if _same(path, source):
                raise InputError(f"{name} = {str(path)!r}: is the {other} file this command reads; "
                                 "choose another output path")
        for other, target in given_out[:i]:
            if _same(path, target):
                raise InputError(f"{name} = {str(path)!r}: is also the {other} output; give each output its own path")


@contextmanager
def staged_folder(path: str | os.PathLike, name: str = "output") -> Iterator[Path]:
    """A hidden empty folder next to the folder ``path``; when the block succeeds its files are moved
    into ``path`` (created if missing, other files kept), else it is removed: a failed step leaves
    ``path`` as it was."""
    target = writable_folder(path, name)
    parent = target if target.is_dir() else target.absolute().parent
    part = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name or 'folder'}.", suffix=".part"))
    try:
        yield part
        for src in sorted(p for p in part.rglob("*") if not p.is_dir()):
            dest = target / src.relative_to(part)
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dest)
    finally:
        shutil.rmtree(part, ignore_errors=True)


@contextmanager
def staged(path: str | os.PathLike, name: str = "output") -> Iterator[Path]:
    """A path of the same file name in a hidden folder next to ``path``, moved onto ``path`` only
    when the block succeeds: a later step that fails (a cross-check after an FMU build) or Ctrl-C
    leaves the old file as it was and nothing else behind."""
    path = output_path(path, name)
    folder = Path(tempfile.mkdtemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part"))
    try:
        yield folder / path.name
        os.replace(folder / path.name, path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def atomic_write(path: str | os.PathLike, data: str | bytes | Callable[[Path], None], *,
                 name: str = "output") -> Path:
    """Write ``data`` (text, bytes, or a callback that writes a given temporary path) to ``path``.

    The file is written next to its target and renamed into place, so a reader
    sees the old file or the new one, never half of one, and a failure leaves
    nothing behind. Permissions follow the umask, as for any ordinary file.
    """
    path = output_path(path, name)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    try:
        os.close(fd)
        if callable(data):
            data(Path(tmp))
        elif isinstance(data, bytes):
            Path(tmp).write_bytes(data)
        else:
            Path(tmp).write_text(data)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 would hide the file from other users
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path
