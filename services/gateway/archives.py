"""Archives of scene-kit scene folders (``POST /v1/batches/archive``): read, checked, re-packed per folder.

Limits are checked from the archive's own directory before anything is extracted (member count, every
member's and the total uncompressed size) and again while reading. Links and devices are refused in every
format (tar link members, zip entries whose Unix mode is a symlink). Every folder is checked as an upload
is: ``scene.json`` a JSON object with ``task``, ``objects`` and ``camera.intrinsics`` (width, height); its
``rgb.png`` and ``depth.png`` PNG images of exactly those dimensions (read from their headers, never
decoded here) within the pixel limit.
"""

from __future__ import annotations

import io
import json
import stat
import tarfile
import zipfile
import zlib
from pathlib import PurePosixPath

from fastapi import HTTPException


def scene_folders(
    data: bytes,
    limit: int,
    max_total: int = 512 * 2**20,
    max_members: int = 4000,
    max_pixels: int = 4096 * 4096,
) -> list[tuple[str, bytes]]:
    """Archive bytes → [(folder name, that folder re-packed as a plain tar)], one per folder with a
    scene.json. Refuses links, absolute or parent paths, too many or too large members, folders that fail
    the checks above, and more than ``limit`` folders."""
    members = _members(data, max_total, max_members)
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
        _check_folder(root, prefix, members, max_pixels)
        buf = io.BytesIO()
        with tarfile.open(fileobj=buf, mode="w") as t:
            for name, content in sorted(members.items()):
                if name.startswith(prefix) and (prefix or "/" not in name.replace("meshes/", "", 1)):
                    info = tarfile.TarInfo(name[len(prefix) :])
                    info.size = len(content)
                    t.addfile(info, io.BytesIO(content))
        out.append((root, buf.getvalue()))
    return out


def _members(data: bytes, max_total: int, max_members: int) -> dict[str, bytes]:
    """Regular-file members of a .zip, .tar or .tar.gz by name; links and devices refused; limits applied
    from the directory first, then to the bytes actually read."""
    members: dict[str, bytes] = {}
    total = 0

    def count(name: str, size: int) -> None:
        nonlocal total
        total += size
        if len(members) >= max_members:
            raise HTTPException(422, f"archive: more than {max_members} files")
        if total > max_total:
            raise HTTPException(422, f"archive: more than {max_total} bytes uncompressed (at {name})")

    try:
        if data[:4] == b"PK\x03\x04":
            with zipfile.ZipFile(io.BytesIO(data)) as z:
                infos = [i for i in z.infolist() if not i.is_dir()]
                if len(infos) > max_members or sum(i.file_size for i in infos) > max_total:
                    raise HTTPException(
                        422, f"archive: over the limits ({max_members} files, {max_total} bytes uncompressed)"
                    )
                for info in infos:
                    if stat.S_ISLNK(info.external_attr >> 16):
                        raise HTTPException(422, f"archive: {info.filename} is a link, not a file")
                    count(info.filename, info.file_size)
                    members[info.filename] = z.read(info)
        else:
            with tarfile.open(fileobj=io.BytesIO(data), mode="r:*") as t:
                for m in t:
                    if m.isdir():
                        continue
                    if not m.isfile():
                        raise HTTPException(422, f"archive: {m.name} is a link or device, not a file")
                    count(m.name, m.size)
                    members[m.name] = t.extractfile(m).read()
    except (tarfile.TarError, zipfile.BadZipFile, EOFError, OSError, zlib.error):
        raise HTTPException(422, "archive: not a readable .tar, .tar.gz or .zip") from None
    return members


def _png_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG header, or None when it is not a PNG."""
    if data[:8] != b"\x89PNG\r\n\x1a\n" or len(data) < 24 or data[12:16] != b"IHDR":
        return None
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _check_folder(root: str, prefix: str, members: dict[str, bytes], max_pixels: int) -> None:
    where = f"archive: {root}"
    try:
        rec = json.loads(members[prefix + "scene.json"])
        intr = rec["camera"]["intrinsics"]
        w, h = int(intr["width"]), int(intr["height"])
        if not (isinstance(rec, dict) and rec["task"] and isinstance(rec["objects"], list)):
            raise ValueError("task and objects are required")
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as exc:
        raise HTTPException(
            422, f"{where}/scene.json: not a scene record ({type(exc).__name__}: {exc})"
        ) from None
    if w * h > max_pixels or w < 1 or h < 1:
        raise HTTPException(422, f"{where}/scene.json: {w}×{h} is outside the pixel limit of {max_pixels}")
    for name in ("rgb.png", "depth.png"):
        data = members.get(prefix + name)
        if data is None:
            raise HTTPException(422, f"{where}/{name}: missing")
        size = _png_size(data)
        if size is None:
            raise HTTPException(422, f"{where}/{name}: not a PNG image")
        if size != (w, h):
            raise HTTPException(422, f"{where}/{name}: {size[0]}×{size[1]}, the scene says {w}×{h}")
