"""``eirl.datasets.bonn``: the fetcher, against local ``file://`` archives (never the network)."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest
from eirl import datasets
from helpers import bonn_dir


@pytest.fixture(scope="module")
def archives(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """The five archives as the University of Bonn publishes them (a folder per set), built
    from the local copy of the dataset, as ``file://`` URLs."""
    bonn = bonn_dir()
    if bonn is None:
        pytest.skip("the Bonn EEG data is not at EIRL_BONN_DIR or ../shared/data/bonn")
    out = tmp_path_factory.mktemp("mirror")
    urls = {}
    for folder in "ZONFS":
        zpath = out / f"{folder.lower()}.zip"
        with zipfile.ZipFile(zpath, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted((bonn / folder).iterdir()):
                z.write(f, f"{folder}/{f.name}")
        urls[folder] = zpath.as_uri()
    return urls


def test_the_manifest_matches_the_dataset() -> None:
    bonn = bonn_dir()
    if bonn is None:
        pytest.skip("the Bonn EEG data is not at EIRL_BONN_DIR or ../shared/data/bonn")
    assert len(datasets._manifest()) == 500
    assert datasets.verify_bonn(bonn) == []


def test_bonn_downloads_verifies_and_then_reuses(archives: dict[str, str], tmp_path: Path) -> None:
    calls: list[str] = []

    def counting(url: str, output_file: object, pooch: object = None) -> None:
        calls.append(url)
        datasets._file_downloader(url, output_file, pooch)

    root = datasets.bonn(tmp_path / "bonn", urls=archives, downloader=counting, progress=False)
    assert root == tmp_path / "bonn" and len(calls) == 5
    assert sorted(p.name for p in root.iterdir()) == [datasets.DOWNLOADED, "F", "N", "O", "S", "Z"]
    assert len(datasets._downloaded(root)) == 500  # the registry of what it placed
    assert datasets.verify_bonn(root) == []
    assert datasets.bonn(root, urls=archives, downloader=counting) == root and len(calls) == 5  # no download
    # One file it downloaded, damaged: only its set is fetched again, and the file replaced.
    damaged = datasets._find(root, "N/N007.txt")
    assert damaged is not None
    damaged.write_text("0\n")
    datasets.bonn(root, urls=archives, downloader=counting)
    assert calls[5:] == [archives["N"]] and datasets.verify_bonn(root) == []


def test_a_corrupt_or_missing_archive_is_a_clear_error(archives: dict[str, str], tmp_path: Path) -> None:
    bad = tmp_path / "bad.zip"
    src = Path(archives["O"].removeprefix("file://"))
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            zout.writestr(info, data.replace(b"1", b"2", 1) if info.filename.endswith("O042.txt") else data)
    with pytest.raises(datasets.DatasetError, match="O042.txt .* does not match its checksum"):
        datasets.bonn(tmp_path / "b1", urls={**archives, "O": bad.as_uri()}, progress=False)
    assert not (tmp_path / "b1" / "O").exists()  # nothing of the bad set is kept
    assert datasets.verify_bonn(tmp_path / "b1") != []
    with pytest.raises(datasets.DatasetError, match="no such file"):
        datasets.bonn(tmp_path / "b2", urls={**archives, "Z": (tmp_path / "absent.zip").as_uri()}, progress=False)
    (tmp_path / "junk.zip").write_bytes(b"not a zip")
    with pytest.raises(datasets.DatasetError, match="not a readable zip"):
        datasets.bonn(tmp_path / "b3", urls={**archives, "Z": (tmp_path / "junk.zip").as_uri()}, progress=False)


def test_fetch_bonn_command_prints_the_verified_folder(archives: dict[str, str], tmp_path: Path) -> None:
    import subprocess
    import sys

    root = datasets.bonn(tmp_path / "bonn", urls=archives, progress=False)
    r = subprocess.run(
        [sys.executable, "-m", "eirl.cli", "fetch-bonn", "--path", str(root), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == str(root)
    (tmp_path / "file").write_text("")
    r = subprocess.run(
        [sys.executable, "-m", "eirl.cli", "fetch-bonn", "--path", str(tmp_path / "file"), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "file" in r.stderr


def test_a_download_never_replaces_the_users_own_recordings(tmp_path: Path) -> None:
    """A folder of the user's own recordings in the Bonn layout: refused before any download,
    the user's file untouched, nothing added."""
    root = tmp_path / "mine"
    (root / "Z").mkdir(parents=True)
    mine = root / "Z" / "Z001.txt"
    mine.write_text("1\n2\n3\n")
    before = mine.stat().st_mtime_ns
    absent = {f: (tmp_path / "absent.zip").as_uri() for f in "ZONFS"}
    with pytest.raises(datasets.DatasetError, match="will not replace"):
        datasets.bonn(root, urls=absent, progress=False)
    assert mine.read_text() == "1\n2\n3\n" and mine.stat().st_mtime_ns == before
    assert sorted(p.relative_to(root).as_posix() for p in root.rglob("*")) == ["Z", "Z/Z001.txt"]


@pytest.mark.parametrize("sub", ["bonn", "a/b/bonn"])
def test_a_failed_download_removes_only_the_folders_it_created(tmp_path: Path, sub: str) -> None:
    absent = {f: (tmp_path / "absent.zip").as_uri() for f in "ZONFS"}
    (tmp_path / "keep").mkdir()
    with pytest.raises(datasets.DatasetError, match="no such file"):
        datasets.bonn(tmp_path / sub, urls=absent, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"]
    # An existing (empty) folder of the user's is kept.
    with pytest.raises(datasets.DatasetError):
        datasets.bonn(tmp_path / "keep", urls=absent, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep"] and list((tmp_path / "keep").iterdir()) == []
