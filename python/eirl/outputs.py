"""The one output policy of every file and folder EIRL writes (README, "Outputs").

- **Whole or not at all.** A file or folder is built under a short temporary name in the folder
  it goes to (``.eirl-tmp-XXXXXXXX``, so a 250-character ``--out`` still fits the filesystem's
  255-byte name limit) and renamed into place; on any failure (a full disk, a read-only folder,
  Ctrl-C) the temporary is removed in a ``finally``, and so are the parent folders the write
  created.
- **Only EIRL's own outputs are replaced.** A folder is EIRL's when its marker
  (:data:`MARKER`, written by :func:`atomic_dir`) lists everything it holds, or when it is empty.
  A file is EIRL's when the registry of its folder (:data:`REGISTRY`, a JSON file updated by
  every file EIRL writes there) names it with its current size and SHA-256: a file the user
  edited, or one EIRL never wrote, is the user's.
- **``--force`` loses nothing.** With ``--force`` an output that is not EIRL's is moved aside to
  ``OUT.replaced-YYYYmmddTHHMMSS`` (a rename, in the same folder) instead of deleted; only EIRL's
  own outputs are ever deleted. The current folder and the folders above it are refused even so.
- **No output is an input.** An output path that is one of the command's inputs, or a folder
  holding one (compared by ``st_dev``/``st_ino`` and by ``realpath``, so symlinks and hard links count)
  is refused before any work, as is an output whose folder cannot be written.

Every command declares its outputs with :func:`add_output` (or ``stages.add_out_args``), which
marks the argparse action (``action.eirl_output``) and adds ``--force``; ``eirl``'s ``main``
calls :func:`preflight` before the command runs. Its inputs are every other option whose value
names a path (``replay:PATH`` included) and the ``$EIRL_DECODER`` / ``$EIRL_BONN_DIR`` the command
falls back on.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import shutil
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

#: The marker file :func:`atomic_dir` puts in every folder it writes: JSON naming every path
#: (relative, ``/``-separated) the folder held when it was written.
MARKER = ".eirl-output"
#: The registry of the files EIRL wrote in a folder: ``{"written_by": "eirl", "files": {name:
#: {"size": N, "sha256": HEX}}}``.
REGISTRY = ".eirl-outputs"
#: The prefix of every temporary file or folder EIRL makes beside an output.
TMP_PREFIX = ".eirl-tmp-"
#: The name limit of common filesystems (ext4, xfs, btrfs, tmpfs, APFS), in bytes.
NAME_MAX = 255
#: Options whose name says they are outputs (``--out``, ``--json``, ``--save-x``, ``--output``,
#: ...): each must be declared with :func:`add_output` (tests/test_output_policy.py checks it).
OUTPUT_NAMES = ("--out", "--output", "--json", "--save", "--write", "--dump", "--report", "--csv")
#: Environment variables a command reads when the option of that ``dest`` is not given.
ENV_INPUTS = {"decoder": "EIRL_DECODER", "bonn": "EIRL_BONN_DIR"}


class OutputExistsError(FileExistsError):
    """An output EIRL will not write there: an existing file or folder it did not write, the
    current folder, one of the command's inputs, a folder it cannot write. One line naming it and
    what to do."""


# ---- declaring outputs -----------------------------------------------------------------------


def add_output(
    p: argparse.ArgumentParser, flag: str, kind: str = "file", *, force_help: str | None = None, **kwargs: Any
) -> argparse.Action:
    """Adds the output option ``flag`` (``type=Path``) of ``kind`` ``"file"``, ``"folder"`` or
    ``"download"`` (a folder that only ever gains the files it fetched, :func:`eirl.datasets.bonn`)
    and, once per parser, ``--force``; marks the action as an output (``action.eirl_output``)."""
    kwargs.setdefault("type", Path)
    action = p.add_argument(flag, **kwargs)
    action.eirl_output = kind  # type: ignore[attr-defined]
    outs = dict(p.get_default("eirl_outputs") or {})
    outs[action.dest] = kind
    p.set_defaults(eirl_outputs=outs)
    if kind != "download" and not any("--force" in a.option_strings for a in p._actions):
        p.add_argument(
            "--force",
            action="store_true",
            help=force_help or "replace an output EIRL did not write (it is kept as OUT.replaced-TIMESTAMP)",
        )
    return action


def looks_like_output(flag: str) -> bool:
    """Whether an option's name says it is an output (:data:`OUTPUT_NAMES`, alone or as a prefix)."""
    return any(flag == n or flag.startswith(n + "-") for n in OUTPUT_NAMES)


# ---- what is EIRL's --------------------------------------------------------------------------


def _tree(folder: Path) -> list[str]:
    """Every path under ``folder`` (files and folders, relative, ``/``-separated), sorted."""
    out = []
    for root, dirs, files in os.walk(folder):
        rel = Path(root).relative_to(folder)
        out.extend((rel / name).as_posix() for name in dirs + files)
    return sorted(out)


def written_by_eirl(folder: Path) -> bool:
    """Whether ``folder`` holds only what the marker of its last :func:`atomic_dir` lists."""
    try:
        listed = json.loads((folder / MARKER).read_text(encoding="utf-8"))["paths"]
    except (OSError, ValueError, KeyError, TypeError):
        return False
    return isinstance(listed, list) and set(_tree(folder)) <= set(listed) | {MARKER}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _read_registry(folder: Path) -> dict[str, Any] | None:
    """The registry of ``folder``: its ``files`` table, ``{}`` when there is none, ``None`` when
    ``.eirl-outputs`` is something else (a user's file: then it is never written)."""
    p = folder / REGISTRY
    if not p.exists() and not p.is_symlink():
        return {}
    try:
        if p.is_symlink() or not p.is_file():
            return None
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("written_by") != "eirl" or not isinstance(data.get("files"), dict):
        return None
    return data["files"]


def file_written_by_eirl(path: Path) -> bool:
    """Whether the file ``path`` is as EIRL wrote it (its folder's registry names it with its
    current size and SHA-256)."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    import stat

    if not stat.S_ISREG(st.st_mode):
        return False
    entry = (_read_registry(path.parent) or {}).get(path.name)
    if not isinstance(entry, dict) or entry.get("size") != st.st_size:
        return False
    try:
        return entry.get("sha256") == _sha256(path)
    except OSError:
        return False


def _register(path: Path, digest: str, size: int) -> None:
    """Adds ``path`` to its folder's registry (best effort: a registry that cannot be written
    only means the file counts as the user's later, the safe side)."""
    folder = path.parent
    files = _read_registry(folder)
    if files is None:
        return
    files = {n: e for n, e in files.items() if n != path.name and (folder / n).is_file()}
    files[path.name] = {"size": size, "sha256": digest}
    data = json.dumps({"written_by": "eirl", "files": files}, indent=1) + "\n"
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=TMP_PREFIX)
    try:
        try:
            os.write(fd, data.encode())
        finally:
            os.close(fd)
        os.chmod(tmp, 0o644)
        os.replace(tmp, folder / REGISTRY)
    except OSError:
        pass
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


# ---- checks ----------------------------------------------------------------------------------


def _aside_name(path: Path) -> Path:
    """A free ``NAME.replaced-YYYYmmddTHHMMSS[-N]`` beside ``path``, shortened (with a hash of the
    name) to fit :data:`NAME_MAX`."""
    stamp = time.strftime("%Y%m%dT%H%M%S")
    name = path.name
    for n in range(1000):
        suffix = f".replaced-{stamp}" + (f"-{n}" if n else "")
        base = name
        if len((base + suffix).encode()) > NAME_MAX:
            short = name.encode()[: NAME_MAX - len(suffix.encode()) - 9].decode("utf-8", "ignore")
            base = f"{short}-{hashlib.sha1(name.encode()).hexdigest()[:8]}"
        cand = path.with_name(base + suffix)
        if not cand.exists() and not cand.is_symlink():
            return cand
    raise OutputExistsError(f"no free name to move {path} aside: choose another --out")


def _writable_ancestor(out: Path) -> None:
    """Raises :class:`OutputExistsError` when the nearest existing folder above ``out`` cannot be
    written (so a read-only folder is refused before any work)."""
    parent = out.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputExistsError(f"cannot write {out}: {parent} is not a folder; choose another --out")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputExistsError(f"cannot write {out}: the folder {parent} is read-only; choose another --out")


def check_out_file(out: Path, force: bool = False) -> Path:
    """Checks that a file may be written at ``out``; returns it as an absolute path. Refused
    (:class:`OutputExistsError`): a folder, and without ``force`` anything else that is there
    and is not a file EIRL wrote (a user's file, a symlink)."""
    out = Path(os.path.abspath(out))
    if out.is_dir() and not out.is_symlink():
        raise OutputExistsError(f"output {out} is a folder: give a file name for --out")
    if (out.exists() or out.is_symlink()) and not force and not file_written_by_eirl(out):
        what = "is a symlink" if out.is_symlink() else "exists and EIRL did not write it"
        raise OutputExistsError(
            f"output {out} {what}: pass --force to replace it (it is kept as {out.name}.replaced-TIMESTAMP), "
            "or choose another --out"
        )
    _writable_ancestor(out)
    return out


def check_out_dir(out: Path, force: bool = False) -> Path:
    """Checks, before any work, that :func:`atomic_dir` may write the output folder ``out``;
    returns it as an absolute path (so ``.`` and ``..`` are named). Raises
    :class:`OutputExistsError` when ``out`` is a file or a symlink, the current folder or one
    above it, or (without ``force``) a folder holding anything EIRL did not write there."""
    out = Path(os.path.abspath(out))
    if out.exists() or out.is_symlink():
        if not out.is_dir() or out.is_symlink():
            raise OutputExistsError(f"output {out} exists and is not a folder: choose another --out")
        if Path.cwd().resolve().is_relative_to(out.resolve()):
            raise OutputExistsError(f"output folder {out} is the current folder or holds it: choose another --out")
        if not force and any(out.iterdir()) and not written_by_eirl(out):
            raise OutputExistsError(
                f"output folder {out} already holds files EIRL did not write: pass --force to replace it "
                f"(it is kept as {out.name}.replaced-TIMESTAMP), or choose another --out"
            )
    _writable_ancestor(out)
    return out


def _paths_in(value: Any) -> Iterator[Path]:
    """The paths an option's value names: a ``Path``, a string naming an existing file or
    folder, ``replay:PATH``, or a list of them."""
    if isinstance(value, (list, tuple)):
        for v in value:
            yield from _paths_in(v)
    elif isinstance(value, Path):
        yield value
    elif isinstance(value, str) and value:
        if value.startswith("replay:"):
            yield Path(value[len("replay:") :])
        elif os.path.lexists(value):
            yield Path(value)


def inputs_of(args: argparse.Namespace) -> list[Path]:
    """Every input path of a parsed command: each option that is not an output and names a
    path, and the environment variables of :data:`ENV_INPUTS` for those options left unset."""
    outs = getattr(args, "eirl_outputs", None) or {}
    found: list[Path] = []
    for dest, value in vars(args).items():
        if dest in outs or dest in ("argv", "func", "eirl_outputs", "command"):
            continue
        if value is None and dest in ENV_INPUTS and os.environ.get(ENV_INPUTS[dest]):
            value = Path(os.environ[ENV_INPUTS[dest]])
        found.extend(_paths_in(value))
    return found


def _within(inner: str, outer: str) -> bool:
    return inner == outer or inner.startswith(outer.rstrip(os.sep) + os.sep)


def check_not_input(out: Path, kind: str, inputs: Iterable[Path], flag: str = "--out") -> None:
    """Raises :class:`OutputExistsError` when ``out`` is one of ``inputs`` (same ``st_dev`` and
    ``st_ino``, or the same ``realpath``) or, for a folder output, holds one."""
    real_out = os.path.realpath(out)
    for inp in inputs:
        real_in = os.path.realpath(inp)
        same = real_in == real_out
        with contextlib.suppress(OSError):
            a, b = os.stat(out), os.stat(inp)
            same = same or (a.st_dev, a.st_ino) == (b.st_dev, b.st_ino)
        holds = kind != "file" and _within(real_in, real_out)
        if same or holds:
            how = "is" if same else "holds"
            raise OutputExistsError(f"output {flag} {out} {how} the input {inp}: choose another {flag}")


def preflight(args: argparse.Namespace) -> None:
    """Every check of the policy on a parsed command, before it runs (``eirl``'s ``main``)."""
    outs: dict[str, str] = getattr(args, "eirl_outputs", None) or {}
    inputs = inputs_of(args)
    force = bool(getattr(args, "force", False))
    for dest, kind in outs.items():
        value = getattr(args, dest, None)
        if value is None:
            continue
        flag = "--" + dest.replace("_", "-")
        if kind == "folder" and Path.cwd().resolve().is_relative_to(Path(value).resolve()):
            check_out_dir(Path(value), force)  # the current folder: its own message first
        check_not_input(Path(value), kind, inputs, flag)
        if kind == "file":
            check_out_file(Path(value), force)
        elif kind == "folder":
            check_out_dir(Path(value), force)


# ---- writing ---------------------------------------------------------------------------------


def _make_parents(folder: Path) -> list[Path]:
    """Creates ``folder`` and the missing folders above it; returns those it created, deepest first."""
    missing = []
    p = folder
    while not p.exists() and p != p.parent:
        missing.append(p)
        p = p.parent
    made: list[Path] = []
    try:
        for d in reversed(missing):
            try:
                d.mkdir()
            except FileExistsError:
                continue
            made.insert(0, d)
    except BaseException:
        remove_created(made)
        raise
    return made


def remove_created(folders: Iterable[Path]) -> None:
    """Removes each of ``folders`` (deepest first) that is empty: only what a write created."""
    for d in folders:
        with contextlib.suppress(OSError):
            d.rmdir()


def _move_aside(path: Path) -> Path:
    aside = _aside_name(path)
    os.replace(path, aside)
    return aside


@contextlib.contextmanager
def atomic_file(out: Path, force: bool = False) -> Iterator[Path]:
    """The one way EIRL writes an output file (``eirl plan``, ``record``, ``stream``, ...).

    Yields a path in a fresh temporary folder beside ``out`` to write the file at (by any
    writer, Rust's included). When the block succeeds the file is renamed onto ``out`` (an
    existing ``out`` that EIRL did not write is moved aside first, with ``force``, see
    :func:`check_out_file`) and added to the folder's registry; in every case the temporary
    folder, and the parent folders made for ``out``, are removed unless they hold the output."""
    out = check_out_file(out, force)
    made = _make_parents(out.parent)
    ok = False
    tmpdir: Path | None = None
    try:
        tmpdir = Path(tempfile.mkdtemp(dir=out.parent, prefix=TMP_PREFIX))
        suffix = out.suffix if len(out.suffix) <= 16 else ""
        tmp = tmpdir / f"out{suffix}"
        yield tmp
        if not tmp.is_file():
            raise OSError(f"nothing was written for {out}")
        os.chmod(tmp, 0o644)
        digest, size = _sha256(tmp), tmp.stat().st_size
        check_out_file(out, force)  # again: the block may have run for long
        if (out.exists() or out.is_symlink()) and not file_written_by_eirl(out):
            _move_aside(out)
        os.replace(tmp, out)
        ok = True
        _register(out, digest, size)
    finally:
        if tmpdir is not None:
            shutil.rmtree(tmpdir, ignore_errors=True)
        if not ok:
            remove_created(made)


def _write_all(fd: int, data: str | bytes) -> None:
    """Writes all of ``data`` to ``fd`` and closes it (a short write is continued, not lost)."""
    try:
        view = memoryview(data.encode() if isinstance(data, str) else data)
        while view:
            view = view[os.write(fd, view) :]
    finally:
        os.close(fd)


def write_file(out: Path, data: str | bytes, force: bool = False) -> None:
    """Writes ``data`` to the output file ``out`` by :func:`atomic_file`."""
    with atomic_file(out, force) as tmp:
        _write_all(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644), data)


def write_atomic(path: Path, data: str | bytes) -> None:
    """Writes ``data`` to ``path`` whole or not at all (a short temporary name, then a rename),
    replacing what is there: for files inside a folder :func:`atomic_dir` is building."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=TMP_PREFIX)
    try:
        _write_all(fd, data)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_dir(out: Path, force: bool = False) -> Iterator[Path]:
    """The one way EIRL writes an output folder (``eirl demo``, ``irl``, ``transfer``, ...).

    Yields a fresh folder next to ``out`` to build in. When the block succeeds, a marker
    (:data:`MARKER`, listing what was written) is added and the folder renamed onto ``out``;
    when the block fails (any exception, Ctrl-C included) it is removed and ``out`` is untouched.
    An existing ``out`` is replaced only if it is empty or holds nothing but what EIRL wrote
    there (its marker says so); with ``force`` any other folder is moved aside to
    ``OUT.replaced-TIMESTAMP``, never deleted. A refusal (:class:`OutputExistsError`, see
    :func:`check_out_dir`) comes before the block runs. Nothing is left beside ``out``."""
    out = check_out_dir(out, force)
    made = _make_parents(out.parent)
    ok = False
    tmp: Path | None = None
    old: Path | None = None
    try:
        tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=TMP_PREFIX))
        yield tmp
        write_atomic(tmp / MARKER, json.dumps({"written_by": "eirl", "paths": _tree(tmp)}) + "\n")
        os.chmod(tmp, 0o755)
        check_out_dir(out, force)  # again: the block may have run for hours
        if out.exists():
            if any(out.iterdir()) and not written_by_eirl(out):
                _move_aside(out)  # only with force (check_out_dir): kept, not deleted
            else:
                _check_removable(out)
                old = Path(tempfile.mkdtemp(dir=out.parent, prefix=TMP_PREFIX))
                os.replace(out, old / "previous")
                try:
                    os.replace(tmp, out)
                except BaseException:
                    os.replace(old / "previous", out)
                    raise
        if not out.exists():
            os.replace(tmp, out)
        ok = True
    finally:
        for d in (tmp, old):
            if d is not None and d.exists():
                _rmtree(d)
        if not ok:
            remove_created(made)


def _check_removable(folder: Path) -> None:
    """Raises :class:`OutputExistsError` naming a subfolder of EIRL's old output ``folder`` that
    this process can neither write nor make writable (so replacing it would leave it behind)."""
    me = os.geteuid()
    for root, dirs, _files in os.walk(folder):
        for d in [root, *(os.path.join(root, n) for n in dirs)]:
            if not os.access(d, os.W_OK | os.X_OK) and os.stat(d).st_uid != me:
                raise OutputExistsError(
                    f"output folder {folder} holds {d}, which cannot be removed (read-only, not yours): "
                    "remove it yourself or choose another --out"
                )


def _rmtree(folder: Path) -> None:
    """Removes a temporary folder of EIRL's whole, read-only subfolders included."""

    def again(func: Any, path: str, _exc: Any) -> None:
        with contextlib.suppress(OSError):
            os.chmod(os.path.dirname(path), 0o700)
            func(path)

    shutil.rmtree(folder, onerror=again)
