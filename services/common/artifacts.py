"""Content-addressed artifact store on a filesystem shared by the gateway and every worker.

An artifact is bytes named by their sha256 (64 hex digits) with a media-type sidecar; writes are atomic
(temporary file + rename), so a reader never sees half a file and two writers of the same content agree.
Arrays are stored as uncompressed ``.npz`` and read back with ``allow_pickle=False``. Ids are validated
before they touch the filesystem: a client can never name a path.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import tempfile
from pathlib import Path

import numpy as np

from services.common.errors import InvalidInputError

_ID = re.compile(r"[0-9a-f]{64}")
NPZ = "application/x-npz"


class ArtifactNotFoundError(KeyError):
    """No artifact with that id."""


class ArtifactStore:
    """``root/ab/abcdef…`` holds the bytes, ``….type`` the media type."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    def _path(self, artifact_id: str) -> Path:
        if not isinstance(artifact_id, str) or not _ID.fullmatch(artifact_id):
            raise InvalidInputError("artifact_id", "must be 64 lowercase hex digits (a sha256)")
        return self.root / artifact_id[:2] / artifact_id

    def put(self, data: bytes, media_type: str = "application/octet-stream") -> str:
        """Store ``data``; returns its id (sha256 hex). Idempotent."""
        aid = hashlib.sha256(data).hexdigest()
        path = self._path(aid)
        if path.exists() and path.with_suffix(".type").exists():
            os.utime(path)  # reused: young again for the retention sweeper
            return aid
        path.parent.mkdir(parents=True, exist_ok=True)
        for target, payload in ((path, data), (path.with_suffix(".type"), media_type.encode())):
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-")
            try:
                with os.fdopen(fd, "wb") as f:
                    f.write(payload)
                os.replace(tmp, target)
            except BaseException:
                Path(tmp).unlink(missing_ok=True)
                raise
        return aid

    def exists(self, artifact_id: str) -> bool:
        return self._path(artifact_id).exists()

    def get(self, artifact_id: str) -> tuple[bytes, str]:
        """(bytes, media type); raises ArtifactNotFoundError."""
        path = self._path(artifact_id)
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            raise ArtifactNotFoundError(artifact_id) from None
        tpath = path.with_suffix(".type")
        media = tpath.read_text() if tpath.exists() else "application/octet-stream"
        return data, media

    def path(self, artifact_id: str) -> Path:
        """Filesystem path of an existing artifact (for streaming responses)."""
        path = self._path(artifact_id)
        if not path.exists():
            raise ArtifactNotFoundError(artifact_id)
        return path

    def remove(self, artifact_id: str, unless_newer_than: float | None = None) -> bool:
        """Delete an artifact; keep it (False) when it was written or reused after ``unless_newer_than``
        (Unix s), which is how a job that is using it right now protects it."""
        path = self._path(artifact_id)
        try:
            if unless_newer_than is not None and path.stat().st_mtime > unless_newer_than:
                return False
        except FileNotFoundError:
            return False
        path.unlink(missing_ok=True)
        path.with_suffix(".type").unlink(missing_ok=True)
        return True

    def sweep(self, max_age: float, max_bytes: int, now: float | None = None) -> dict[str, int]:
        """Retention: remove artifacts not written (or reused) for ``max_age`` seconds, then the oldest
        until the store holds at most ``max_bytes``. Returns the counts removed and kept and bytes left."""
        import time

        now = time.time() if now is None else now
        files = []
        for p in self.root.glob("??/*"):
            if p.suffix == ".type" or p.name.startswith(".tmp-") or not _ID.fullmatch(p.name):
                continue
            try:
                st = p.stat()
            except FileNotFoundError:
                continue
            files.append((st.st_mtime, st.st_size, p))
        files.sort()
        removed = 0
        total = sum(f[1] for f in files)
        for mtime, size, p in files:
            if now - mtime <= max_age and total <= max_bytes:
                break
            p.unlink(missing_ok=True)
            p.with_suffix(".type").unlink(missing_ok=True)
            removed += 1
            total -= size
        return {"removed": removed, "kept": len(files) - removed, "bytes": total}

    def put_arrays(self, **arrays: np.ndarray) -> str:
        """Store named arrays as one uncompressed ``.npz`` (no object arrays)."""
        buf = io.BytesIO()
        np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
        return self.put(buf.getvalue(), NPZ)

    def get_arrays(self, artifact_id: str) -> dict[str, np.ndarray]:
        data, _ = self.get(artifact_id)
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}


def remove_expired_job_artifacts(
    store, artifacts: ArtifactStore, now: float | None = None, grace: float = 3600.0
) -> int:
    """Remove the artifacts whose every job record has expired in ``store`` (a job's inputs, stage outputs
    and result go with its record), except those written or reused within ``grace`` s, which a running job
    may be using. Artifacts no job referenced are left to the age and size rules. Returns how many."""
    import time

    now = time.time() if now is None else now
    removed = 0
    while True:
        ids = store.expired_artifacts(now)
        if not ids:
            return removed
        removed += sum(artifacts.remove(i, unless_newer_than=now - grace) for i in ids)
        store.forget_artifacts(ids)
