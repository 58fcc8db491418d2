"""Fetchers for the public data EIRL works with.

>>> from eirl import datasets
>>> root = datasets.bonn()  # doctest: +SKIP
>>> sorted(p.name for p in root.iterdir())  # doctest: +SKIP
['F', 'N', 'O', 'S', 'Z']

:func:`bonn` downloads the Bonn epilepsy EEG dataset (Andrzejak et al., Phys. Rev. E 64, 061907,
2001; CC BY 4.0; five zip archives, about 3 MB) from the University of Bonn with ``pooch``, unpacks
it into ``Z/ O/ N/ F/ S/`` and checks every one of the 500 recordings against the MD5 checksums
shipped with EIRL (``eirl/data/bonn-md5sums.txt``, the checksums of the files EIRL's decoder was
trained and tested on). The folder it returns is what ``--data``, ``--bonn`` and
``EIRL_BONN_DIR`` take. A folder that already holds the verified files is returned without a
download.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from . import eeg
from .outputs import TMP_PREFIX, _make_parents, add_output, remove_created, write_atomic

#: Where each set's archive is published (the University of Bonn's download page,
#: https://www.ukbonn.de/epileptologie/arbeitsgruppen/ag-lehnertz-neurophysik/downloads/).
BONN_ARCHIVES = {
    "Z": "https://www.ukbonn.de/site/assets/files/21874/z.zip",
    "O": "https://www.ukbonn.de/site/assets/files/21872/o.zip",
    "N": "https://www.ukbonn.de/site/assets/files/21871/n.zip",
    "F": "https://www.ukbonn.de/site/assets/files/21870/f.zip",
    "S": "https://www.ukbonn.de/site/assets/files/21875/s.zip",
}
MD5SUMS = eeg.DATA_DIR / "bonn-md5sums.txt"


class DatasetError(OSError):
    """A download that failed, or files that do not match their checksums."""


def _manifest() -> dict[str, str]:
    """``"Z/Z001.txt"`` -> its MD5."""
    out = {}
    for line in MD5SUMS.read_text().splitlines():
        digest, name = line.split()
        out[name] = digest
    return out


def _md5(path: Path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def _find(root: Path, name: str) -> Path | None:
    """``Z/Z001.txt`` under ``root``: the name as published first, then with the other case of
    extension (some published files end in ``.TXT``)."""
    for p in (root / name, root / Path(name).with_suffix(".txt"), root / Path(name).with_suffix(".TXT")):
        if p.is_file():
            return p
    return None


def verify_bonn(root: str | Path) -> list[str]:
    """The recordings under ``root`` that are missing or differ from the shipped checksums."""
    root = Path(root)
    bad = []
    for name, digest in _manifest().items():
        p = _find(root, name)
        if p is None or _md5(p) != digest:
            bad.append(name)
    return bad


def _file_downloader(url: str, output_file: Any, _pooch: Any = None) -> None:
    """pooch downloader for ``file://`` URLs (a local mirror, and the tests)."""
    from urllib.parse import urlparse
    from urllib.request import url2pathname

    source = Path(url2pathname(urlparse(url).path))
    if not source.is_file():
        raise DatasetError(f"{url}: no such file")
    if hasattr(output_file, "write"):
        output_file.write(source.read_bytes())
    else:
        shutil.copyfile(source, output_file)


def bonn(
    path: str | Path | None = None,
    *,
    urls: dict[str, str] | None = None,
    progress: bool = True,
    downloader: Callable[..., Any] | None = None,
) -> Path:
    """The Bonn EEG dataset in ``path`` (default: ``$EIRL_BONN_DIR``, else pooch's cache folder
    for eirl), downloaded and verified if it is not there yet; returns the folder.

    ``urls`` maps each folder (``Z O N F S``) to its archive (a mirror, or ``file://`` URLs);
    raises :class:`DatasetError` when a download fails or a file does not match its checksum
    (nothing is left in ``path`` then but the files that were already verified).
    """
    try:
        import pooch
    except ImportError as e:  # pragma: no cover - pooch is a dependency of the wheel
        raise DatasetError("eirl.datasets needs pooch: pip install pooch") from e
    if path is None:
        path = os.environ.get("EIRL_BONN_DIR") or pooch.os_cache("eirl") / "bonn"
    root = Path(path)
    bad = verify_bonn(root)
    if not bad:
        return root
    urls = dict(BONN_ARCHIVES, **(urls or {}))
    manifest = _manifest()
    # Never over a file it did not fetch: a recording there that differs from the published one
    # and that no earlier download of eirl's placed (its registry, DOWNLOADED) is the user's;
    # refused before any download.
    fetched = _downloaded(root)
    for name in bad:
        for p in (root / name, root / Path(name).with_suffix(".TXT"), root / Path(name).with_suffix(".txt")):
            rel = p.relative_to(root).as_posix()
            if (p.exists() or p.is_symlink()) and not (rel in fetched and p.is_file() and not p.is_symlink()):
                raise DatasetError(
                    f"{p} exists and is not the published Bonn recording: eirl will not replace a file it "
                    "did not download; move it away or give another --path"
                )
    if root.exists() and not root.is_dir():
        raise DatasetError(f"{root} exists and is not a folder: give another --path")
    made = _make_parents(root)
    log = pooch.get_logger()
    level = log.level
    if not progress:  # quiet: pooch's "Downloading ..." lines would break a one-line error
        log.setLevel("WARNING")
    try:
        _fetch(root, urls, manifest, bad, progress, downloader, pooch, made)
    except BaseException:
        remove_created(made)
        raise
    finally:
        log.setLevel(level)
    bad = verify_bonn(root)
    if bad:
        raise DatasetError(f"{len(bad)} Bonn recordings under {root} are missing or corrupt, e.g. {bad[0]}")
    return root


def _fetch(
    root: Path,
    urls: dict[str, str],
    manifest: dict[str, str],
    bad: list[str],
    progress: bool,
    downloader: Callable[..., Any] | None,
    pooch: Any,
    made: list[Path],
) -> None:
    """Downloads, checks and moves into ``root`` each set with a recording in ``bad``; adds the
    set folders it creates to ``made`` (deepest first)."""
    for folder, url in urls.items():
        wanted = [n for n in manifest if n.startswith(folder + "/")]
        if not any(n.startswith(folder + "/") for n in bad):
            continue
        with tempfile.TemporaryDirectory(dir=root, prefix=f"{TMP_PREFIX}{folder}-") as tmp:
            get = downloader or (
                _file_downloader if url.startswith("file:") else pooch.HTTPDownloader(progressbar=progress)
            )
            try:
                archive = pooch.retrieve(url, known_hash=None, fname=f"{folder}.zip", path=tmp, downloader=get)
            except Exception as e:  # pooch raises requests' errors, OSError, ValueError …
                raise DatasetError(f"downloading the Bonn set {folder} from {url} failed: {e}") from e
            try:
                files = pooch.Unzip(extract_dir=os.path.join(tmp, "x"))(archive, "download", None)
            except Exception as e:
                raise DatasetError(f"the Bonn archive {url} is not a readable zip file: {e}") from e
            by_name = {Path(f).name.upper(): Path(f) for f in files}
            staged = []
            for name in wanted:
                src = by_name.get(Path(name).name.upper())
                if src is None:
                    raise DatasetError(f"the Bonn archive {url} has no {Path(name).name}")
                if _md5(src) != manifest[name]:
                    raise DatasetError(
                        f"{Path(name).name} from {url} does not match its checksum: the archive differs from "
                        "the published dataset (a changed or corrupt download); try again or use a mirror"
                    )
                if name in bad:  # the verified ones stay as they are
                    staged.append((src, root / name))
            for d in _make_parents(root / folder):
                made.insert(0, d)
            for src, dst in staged:
                _place(src, dst, root)


#: The registry of the recordings :func:`bonn` placed in a folder (JSON: ``{"written_by": "eirl",
#: "files": [...]}``); only those are ever replaced (when damaged).
DOWNLOADED = ".eirl-download"


def _downloaded(root: Path) -> set[str]:
    """The files an earlier :func:`bonn` placed under ``root`` (by its registry)."""
    try:
        data = json.loads((root / DOWNLOADED).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return set()
    if not isinstance(data, dict) or data.get("written_by") != "eirl" or not isinstance(data.get("files"), list):
        return set()
    return {f for f in data["files"] if isinstance(f, str)}


def _record_downloaded(root: Path, names: set[str]) -> None:
    """Adds ``names`` to the registry of ``root`` (written whole; a user's file of that name is
    never replaced)."""
    reg = root / DOWNLOADED
    if reg.exists() and not _downloaded(root):
        return
    write_atomic(reg, json.dumps({"written_by": "eirl", "files": sorted(_downloaded(root) | names)}) + "\n")


def _place(src: Path, dst: Path, root: Path) -> None:
    """Moves the downloaded ``src`` to ``dst``, recorded in ``root``'s registry first. Never over a
    file it did not download: a file there that is not in the registry (appeared meanwhile) is
    refused; one that is (a damaged earlier download) is replaced."""
    rel = dst.relative_to(root).as_posix()
    if dst.exists() or dst.is_symlink():
        if rel not in _downloaded(root) or dst.is_symlink():
            raise DatasetError(f"{dst} appeared during the download: eirl will not replace it")
        os.replace(src, dst)
        return
    _record_downloaded(root, {rel})
    try:
        os.link(src, dst)  # fails if dst appeared meanwhile: never over it
        return
    except FileExistsError:
        raise DatasetError(f"{dst} appeared during the download: eirl will not replace it") from None
    except OSError:
        pass  # a filesystem without hard links
    if dst.exists() or dst.is_symlink():
        raise DatasetError(f"{dst} appeared during the download: eirl will not replace it")
    os.replace(src, dst)


def add_parser(sub: Any) -> None:
    """Registers ``eirl fetch-bonn``."""
    p = sub.add_parser(
        "fetch-bonn",
        help="download and verify the Bonn EEG dataset; prints its folder",
        description="Downloads the Bonn EEG dataset (Andrzejak et al. 2001, CC BY 4.0) from the University of "
        "Bonn, checks every recording against the checksums shipped with eirl and prints the folder, for "
        "--data, --bonn or EIRL_BONN_DIR. A folder that already holds the verified files is not downloaded again.",
    )
    add_output(p, "--path", "download", help="where to put it (default: $EIRL_BONN_DIR, else pooch's cache for eirl)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_run)


def _run(args: Any) -> int:
    print(bonn(args.path, progress=not args.quiet))
    return 0
