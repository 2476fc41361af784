"""Readers of the published AGD20K and PIAD layouts, and the evaluators that score a method's predictions
on them. Every problem with the data (a missing folder or file, an unreadable image, a size or count that
does not match) raises :class:`DatasetError` naming the file; nothing is scored or written half-way.

**AGD20K** (as released; read by the Cross-View-AG test code): ``DATA/{Seen,Unseen}/testset/GT/
{affordance}/{object}/NAME.png`` (8-bit grey ground-truth heat maps; the egocentric images beside them in
``testset/egocentric`` are not needed to score). The prediction folder mirrors the ground truth's relative
paths: ``PRED/{affordance}/{object}/NAME.png``, any size, 8- or 16-bit grey (colour is converted to grey);
every ground-truth file needs its prediction.

**PIAD** (as released with IAGNet): a setting folder ``DATA`` (e.g. ``Data/Unseen``) holding
``Img_Test.txt`` and ``Point_Test.txt``, one path per line, paired by line number. Image names end in
``_{Object}_{affordance}_{k}.jpg`` (the affordance is the second-to-last ``_`` field); point files are text,
one point per line: ``shape_id object x y z`` and 17 affordance columns in IAGNet's order (``AFFORDANCES``).
Listed paths are taken as they are when they exist, else relative to ``DATA``, its parent or its
grandparent (the lists name paths relative to the IAGNet checkout). The prediction is a ``.npy`` of shape
(samples, points) — or (samples, points, 1) — in the order of ``Img_Test.txt``, scores in [0, 1].
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from services.common.errors import InvalidInputError
from services.evaluation.metrics import AGD20KResult, MetricInputError, PIADResult, agd20k_scores, piad_scores

AFFORDANCES = (
    "grasp",
    "contain",
    "lift",
    "open",
    "lay",
    "sit",
    "support",
    "wrapgrasp",
    "pour",
    "move",
    "display",
    "push",
    "listen",
    "wear",
    "press",
    "cut",
    "stab",
)


class DatasetError(InvalidInputError):
    """The data or the predictions do not have the expected layout; the message names the file."""

    def __init__(self, path: Path | str, message: str) -> None:
        super().__init__(str(path), message)


def _read_grey(path: Path, what: str) -> np.ndarray:
    import cv2

    if not path.is_file():
        raise DatasetError(path, f"no such file ({what})")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DatasetError(path, f"not a readable image ({what})")
    if img.ndim == 3:
        if img.shape[2] not in (3, 4):
            raise DatasetError(path, f"{img.shape[2]} channels; expected grey or colour")
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY)
    return img


def agd20k_gt_files(data: Path, split: str) -> list[Path]:
    """Every ground-truth map of the split, as paths relative to its ``testset/GT`` folder (sorted)."""
    gt_root = Path(data) / split / "testset" / "GT"
    if not gt_root.is_dir():
        raise DatasetError(
            gt_root, "no such folder (expected DATA/{Seen,Unseen}/testset/GT/{affordance}/{object}/)"
        )
    files = sorted(p.relative_to(gt_root) for p in gt_root.glob("*/*/*.png"))
    if not files:
        raise DatasetError(gt_root, "holds no {affordance}/{object}/NAME.png ground-truth maps")
    return files


def evaluate_agd20k(data: Path, pred: Path, split: str = "Unseen", native: bool = False) -> AGD20KResult:
    """Score the prediction folder against the split's ground truth (see the module docstring)."""
    import cv2

    if split not in ("Seen", "Unseen"):
        raise DatasetError(split, "the split is Seen or Unseen")
    pred = Path(pred)
    if not pred.is_dir():
        raise DatasetError(pred, "no such prediction folder")
    gt_root = Path(data) / split / "testset" / "GT"
    result = AGD20KResult()
    for rel in agd20k_gt_files(Path(data), split):
        gt = cv2.imread(str(gt_root / rel), cv2.IMREAD_GRAYSCALE)  # as the reference's process_gt.py
        if gt is None:
            raise DatasetError(gt_root / rel, "not a readable image (ground truth)")
        p = _read_grey(pred / rel, "prediction for this ground-truth map")
        try:
            scores = agd20k_scores(p.astype(np.float64), gt.astype(np.float64), native)
        except MetricInputError as exc:
            raise DatasetError(pred / rel, str(exc)) from None
        result.add(str(rel), rel.parts[0], scores)
    return result


def _resolve(listed: str, data: Path, list_file: Path, line: int) -> Path:
    p = Path(listed)
    candidates = [p] if p.is_absolute() else [p, data / p, data.parent / p, data.parent.parent / p]
    for c in candidates:
        if c.is_file():
            return c
    raise DatasetError(
        list_file, f"line {line}: {listed!r} not found (as is, or under {data} or its parents)"
    )


def _read_list(path: Path) -> list[str]:
    if not path.is_file():
        raise DatasetError(path, "no such file (a PIAD setting folder holds Img_Test.txt and Point_Test.txt)")
    return [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]


def piad_affordance(image_path: str, list_file: Path, line: int) -> str:
    """The affordance named by a PIAD image path (``…_{Object}_{affordance}_{k}.jpg``)."""
    parts = Path(image_path).name.split("_")
    aff = parts[-2] if len(parts) >= 3 else ""
    if aff not in AFFORDANCES:
        raise DatasetError(list_file, f"line {line}: {image_path!r} names no PIAD affordance ({aff!r})")
    return aff


def read_piad_points(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """A PIAD point file → (points (N, 3), affordance labels (N, 17))."""
    try:
        rows = [ln.split()[2:] for ln in path.read_text().splitlines() if ln.strip()]
        a = np.array(rows, dtype=np.float64)
    except (ValueError, OSError) as exc:
        raise DatasetError(path, f"not a PIAD point file: {exc}") from None
    if a.ndim != 2 or a.shape[1] != 3 + len(AFFORDANCES):
        raise DatasetError(path, f"expected 'id object x y z' + {len(AFFORDANCES)} labels per line")
    return a[:, :3], a[:, 3:]


def load_piad(data: Path) -> tuple[np.ndarray, list[str]]:
    """The test set's ground truth: (samples, points) scores of each sample's affordance, and the names."""
    data = Path(data)
    img_list, pt_list = data / "Img_Test.txt", data / "Point_Test.txt"
    imgs, pts = _read_list(img_list), _read_list(pt_list)
    if len(imgs) != len(pts):
        raise DatasetError(pt_list, f"{len(pts)} point files for {len(imgs)} images in {img_list}")
    gts, affs = [], []
    for i, (img, pt) in enumerate(zip(imgs, pts, strict=True), start=1):
        aff = piad_affordance(img, img_list, i)
        _, labels = read_piad_points(_resolve(pt, data, pt_list, i))
        if gts and len(labels) != len(gts[0]):
            raise DatasetError(pt, f"{len(labels)} points; the first file has {len(gts[0])}")
        gts.append(labels[:, AFFORDANCES.index(aff)])
        affs.append(aff)
    if not gts:
        raise DatasetError(img_list, "lists no sample")
    return np.stack(gts), affs


def load_scores(path: Path, what: str) -> np.ndarray:
    """A (samples, points) ``.npy`` score array ((samples, points, 1) is squeezed)."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(path, f"no such file ({what})")
    try:
        a = np.load(path, allow_pickle=False)
    except (ValueError, OSError) as exc:
        raise DatasetError(path, f"not a readable .npy array: {exc}") from None
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim != 2:
        raise DatasetError(path, f"expected (samples, points), got shape {a.shape}")
    return a.astype(np.float64)


def evaluate_piad(data: Path, pred: Path) -> PIADResult:
    """Score a prediction array against a PIAD setting folder (see the module docstring)."""
    gts, affs = load_piad(Path(data))
    p = load_scores(pred, "prediction")
    if p.shape != gts.shape:
        raise DatasetError(pred, f"shape {p.shape}; the test set is {gts.shape} (samples, points)")
    try:
        return piad_scores(p, gts, affs)
    except MetricInputError as exc:
        raise DatasetError(pred, str(exc)) from None


def evaluate_piad_arrays(pred: Path, gt: Path, affordances: Path | None = None) -> PIADResult:
    """Score plain arrays: ``pred`` and ``gt`` (N, 2048) ``.npy`` in [0, 1], optional JSON list naming each
    row's affordance."""
    p, g = load_scores(pred, "prediction"), load_scores(gt, "ground truth")
    names = None
    if affordances is not None:
        try:
            names = json.loads(Path(affordances).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise DatasetError(affordances, f"not a readable JSON list: {exc}") from None
        if not (isinstance(names, list) and all(isinstance(n, str) for n in names)):
            raise DatasetError(affordances, "must be a JSON list of affordance names, one per row")
    try:
        return piad_scores(p, g, names)
    except MetricInputError as exc:
        raise DatasetError(pred, str(exc)) from None
