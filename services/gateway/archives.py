"""Archives of scene-kit scene folders (``POST /v1/batches/archive``): read, checked, re-packed per folder."""

from __future__ import annotations

import io
import tarfile
import zipfile
from pathlib import PurePosixPath

from fastapi import HTTPException


def scene_folders(data: bytes, limit: int, max_member: int = 256 * 2**20) -> list[tuple[str, bytes]]:
    """Archive bytes → [(folder name, that folder re-packed as a plain tar)], one per folder with a
    scene.json. Refuses links, absolute or parent paths, and more than ``limit`` folders."""
    members = _members(data, max_member)
    for name in members:
        p = PurePosixPath(name)
        if p.is_absolute() or ".." in p.parts or "\\" in name:
            raise HTTPException(422, f"archive: unsafe member path {name!r}")
    roots = sorted(str(PurePosixPath(n).parent) for n in members if PurePosixPath(n).name == "scene.json")
    if not roots:
        raise HTTPException(422, "archive: no scene folder (a folder with scene.json) inside")
    if len(roots) > limit:
        raise HTTPException(422, f"archive: {len(roots)} scene folders, at most {limit} per batch")
    out = []
    for root in roots:
        prefix = "" if root == "." else root + "/"
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as t:
            for name, content in sorted(members.items()):
                if name.startswith(prefix) and (prefix or "/" not in name.replace("meshes/", "", 1)):
                    info = tarfile.TarInfo(name[len(prefix) :])
                    info.size = len(content)
                    t.addfile(info, io.BytesIO(content))
        out.append((root, buf.getvalue()))
    return out


def _members(data: bytes, max_member: int) -> dict[str, bytes]:
    """Regular-file members of a .zip, .tar or .tar.gz by name; links and devices refused."""
    members: dict[str, bytes] = {}
    try:
        if data[:4] == b"PK\x03\x04":
            with zipfile.ZipFile(io.BytesIO(data)) as z:
                for info in z.infolist():
                    if info.is_dir():
                        continue
                    if info.file_size > max_member:
                        raise HTTPException(422, f"archive: {info.filename} is too large")
                    members[info.filename] = z.read(info)
        else:
            with tarfile.open(fileobj=io.BytesIO(data), mode="r:*") as t:
                for m in t.getmembers():
                    if m.isdir():
                        continue
                    if not m.isfile():
                        raise HTTPException(422, f"archive: {m.name} is a link or device, not a file")
                    if m.size > max_member:
                        raise HTTPException(422, f"archive: {m.name} is too large")
                    members[m.name] = t.extractfile(m).read()
    except (tarfile.TarError, zipfile.BadZipFile, EOFError, OSError):
        raise HTTPException(422, "archive: not a readable .tar, .tar.gz or .zip") from None
    return members
