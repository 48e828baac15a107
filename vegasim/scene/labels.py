"""Object labels for the Gaussians of a PLY: which object each Gaussian belongs to.

Where labels come from, in the order :func:`resolve_labels` tries them:

1. A file given by the user (``scene.labels``), recognised by its content:

   - a JSON array of integers, one per Gaussian;
   - a ``.npy`` 1-D integer array (or whole-number floats), one per Gaussian;
   - a point-cloud segmentation export as shipped with the real scene (Segments.ai-style
     JSON): per-Gaussian instance ids in
     ``dataset.samples[0].labels["ground-truth"].attributes.point_annotations``, each instance
     (``attributes.annotations``: ``id``, ``category_id``) naming a category of
     ``dataset.task_attributes.categories`` (``id``, ``name``); id 0 is "unlabelled";
   - vegasim's own ``labels.json`` (written by ``vegasim scene``): ``object_ids`` per Gaussian
     and ``objects`` with names and roles;
   - Gaussian Grouping classifier weights (``.pt``/``.pth``, ``.safetensors``, ``.npz`` with
     ``weight`` [C, 16] and ``bias`` [C], or a 2-D ``.npy`` [C, 16] / [C, 17] whose last
     column is the bias): the PLY must then carry Gaussian Grouping's identity features
     ``obj_dc_0..15``, and each Gaussian's object is ``argmax(weight @ obj_dc + bias)``,
     what Gaussian Grouping's ``edit_object_removal.py`` does with its 1×1-conv classifier
     (whose weight is [C, 16, 1, 1]; trailing unit axes are squeezed; softmax does not change
     the argmax).

2. The PLY's own ``object_id`` property.

3. A spatial clustering of the Gaussian means into ``cluster_objects`` objects: k-means++ in
   numpy (:func:`kmeans_labels`), seeded, a fixed number of Lloyd iterations. Good enough to
   give a scene without labels several objects to cull and schedule; not a segmentation.

Ids are kept as given (a motion in a scenario names objects by these ids); label 0 stays an
object of its own (the real scene's "unlabelled" Gaussians: the background).
"""

from __future__ import annotations

import json
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UserError
from .base import ObjectInfo, Role
from .ply import PlyFile

IDENTITY_DIM = 16  # Gaussian Grouping's identity encoding length (obj_dc_0..15)
VEGASIM_LABELS_FORMAT = "vegasim-labels/1"


@dataclass(frozen=True, eq=False)
class Labels:
    """Per-Gaussian object ids with the names (and, when known, roles) of the objects."""

    ids: np.ndarray  # [N] int32
    names: Mapping[int, str] = field(default_factory=dict)
    roles: Mapping[int, Role] = field(default_factory=dict)
    source: str = ""  # where the labels came from, for logs and reports

    def __post_init__(self) -> None:
        ids = np.ascontiguousarray(self.ids, np.int32)
        ids.flags.writeable = False
        object.__setattr__(self, "ids", ids)

    @property
    def n(self) -> int:
        return int(self.ids.shape[0])

    @property
    def object_ids(self) -> list[int]:
        """Sorted ids present."""
        return [int(i) for i in np.unique(self.ids)]

    def name_of(self, oid: int) -> str:
        return self.names.get(oid, f"object_{oid}")

    def object_infos(self, dynamic: Collection[int] = ()) -> tuple[ObjectInfo, ...]:
        """One :class:`ObjectInfo` per id present, ascending. Roles: as recorded, else
        ``dynamic`` for ids in ``dynamic``, ``background`` for an "unlabelled" id 0, else
        ``static``."""
        ids, counts = np.unique(self.ids, return_counts=True)
        out = []
        for oid, cnt in zip(ids.tolist(), counts.tolist()):
            if oid in dynamic:
                role: Role = "dynamic"
            elif oid in self.roles:
                role = self.roles[oid]
            elif oid == 0 and self.names.get(0, "") == "unlabelled":
                role = "background"
            else:
                role = "static"
            out.append(ObjectInfo(oid, self.name_of(oid), role, cnt))
        return tuple(out)


# -- helpers -----------------------------------------------------------------------------
def relabel_dense(ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Map arbitrary ids [N] to 0..K-1 keeping their order: ``(dense [N] int32, uniq [K])``
    with ``uniq[dense] == ids``. A label 0 among non-negative ids stays 0."""
    uniq, dense = np.unique(np.asarray(ids), return_inverse=True)
    return dense.astype(np.int32).reshape(-1), uniq


def _integral(a: np.ndarray, where: str, what: str) -> np.ndarray:
    """An array of whole numbers as int32, or a one-line :class:`UserError`."""
    a = np.asarray(a)
    if a.ndim != 1:
        raise UserError(f"{what}: expected a 1-D array of labels, got shape {a.shape}", where=where)
    if a.dtype.kind in "iub":
        if a.size and (a.min() < np.iinfo(np.int32).min or a.max() > np.iinfo(np.int32).max):
            raise UserError(f"{what}: labels do not fit in int32", where=where)
        return a.astype(np.int32)
    if a.dtype.kind != "f":
        raise UserError(f"{what}: expected integer labels, got {a.dtype}", where=where)
    r = np.rint(a)
    bad = ~np.isfinite(a) | (r != a)
    if bad.any():
        i = int(np.argmax(bad))
        raise UserError(f"{what}: label {a[i]!r} at index {i} is not a whole number", where=where)
    if r.size and (r.min() < np.iinfo(np.int32).min or r.max() > np.iinfo(np.int32).max):
        raise UserError(f"{what}: labels do not fit in int32", where=where)
    return r.astype(np.int32)


# -- label files -------------------------------------------------------------------------
def _check_is_file(path: Path) -> None:
    """A labels path must be an existing regular file: a folder or a missing path is a
    UserError saying which."""
    if path.is_file():
        return
    if path.is_dir():
        raise UserError(
            "is a folder, expected a label file (.json, .npy) or classifier weights",
            where=str(path),
        )
    raise UserError(
        "label file not found" if not path.exists() else "not a regular file", where=str(path)
    )


def read_label_file(path: str | Path) -> Labels:
    """A sidecar label file (JSON array, ``.npy`` array, the real scene's segmentation
    export, or vegasim's ``labels.json``); see the module docstring."""
    path = Path(path)
    where = str(path)
    _check_is_file(path)
    if path.suffix.lower() == ".npy":
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as e:
            raise UserError(f"not a readable .npy array ({e})", where=where) from None
        return Labels(_integral(arr, where, "npy"), source=f"file:{path.name}")
    if path.suffix.lower() != ".json":
        raise UserError(
            "unknown label file type; expected .json, .npy (labels) or .pt/.pth/.safetensors/"
            ".npz (a Gaussian Grouping classifier)",
            where=where,
        )
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise UserError(f"not JSON ({e})", where=where) from None
    except (OSError, RecursionError) as e:
        raise UserError(f"cannot read ({getattr(e, 'strerror', None) or e})", where=where) from None
    if isinstance(data, list):
        try:
            arr = np.asarray(data, dtype=np.float64)
        except (TypeError, ValueError):
            raise UserError("expected a JSON array of integer labels", where=where) from None
        return Labels(_integral(arr, where, "JSON array"), source=f"file:{path.name}")
    if isinstance(data, dict) and data.get("format") == VEGASIM_LABELS_FORMAT:
        return _vegasim_labels(data, where, path.name)
    if isinstance(data, dict) and "dataset" in data:
        return _segmentation_export(data, where, path.name)
    raise UserError(
        "expected a JSON array of labels, a segmentation export (dataset.samples[0]...) or a "
        f"vegasim labels.json (format {VEGASIM_LABELS_FORMAT!r})",
        where=where,
    )


def _segmentation_export(data: dict, where: str, name: str) -> Labels:
    """The real scene's export: instance id per point, instance -> category -> name."""
    try:
        ds = data["dataset"]
        attrs = ds["samples"][0]["labels"]["ground-truth"]["attributes"]
        points = attrs["point_annotations"]
    except (KeyError, IndexError, TypeError):
        raise UserError(
            "segmentation export without "
            "dataset.samples[0].labels['ground-truth'].attributes.point_annotations",
            where=where,
        ) from None
    try:
        arr = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError):
        raise UserError("point_annotations must be a list of numbers", where=where) from None
    ids = _integral(arr, where, "point_annotations")
    cats = {}
    for c in (ds.get("task_attributes") or {}).get("categories") or []:
        if isinstance(c, dict) and "id" in c:
            cats[int(c["id"])] = str(c.get("name", f"category_{c['id']}"))
    inst_cat = {}
    for a in attrs.get("annotations") or []:
        if isinstance(a, dict) and "id" in a and "category_id" in a:
            inst_cat[int(a["id"])] = int(a["category_id"])
    # Several instances of one category get their instance id appended to stay distinct.
    per_cat: dict[int, int] = {}
    for c in inst_cat.values():
        per_cat[c] = per_cat.get(c, 0) + 1
    names = {0: "unlabelled"}
    for inst, c in inst_cat.items():
        base = cats.get(c, f"category_{c}")
        names[inst] = base if per_cat[c] == 1 else f"{base} #{inst}"
    roles: dict[int, Role] = {0: "background"}
    return Labels(ids, names, roles, source=f"file:{name}")


def _vegasim_labels(data: dict, where: str, name: str) -> Labels:
    try:
        arr = np.asarray(data["object_ids"], dtype=np.float64)
    except KeyError:
        raise UserError("vegasim labels.json without 'object_ids'", where=where) from None
    except (TypeError, ValueError):
        raise UserError("object_ids must be a list of integers", where=where) from None
    ids = _integral(arr, where, "object_ids")
    names, roles = {}, {}
    for i, o in enumerate(data.get("objects") or []):
        if not isinstance(o, dict) or "id" not in o:
            raise UserError(f"objects[{i}] must be an object with an 'id'", where=where)
        oid = int(o["id"])
        if "name" in o:
            names[oid] = str(o["name"])
        if o.get("role") in ("background", "static", "dynamic"):
            roles[oid] = o["role"]
    return Labels(ids, names, roles, source=f"file:{name}")


def write_labels_json(path: str | Path, ids: np.ndarray, objects: tuple[ObjectInfo, ...]) -> None:
    """vegasim's ``labels.json``: object id per Gaussian (frame order) plus each object's
    name, role and Gaussian count. :func:`read_label_file` reads it back."""
    doc = {
        "format": VEGASIM_LABELS_FORMAT,
        "objects": [
            {"id": o.id, "name": o.name, "role": o.role, "n_gaussians": o.n_gaussians}
            for o in objects
        ],
        "object_ids": np.asarray(ids, np.int64).tolist(),
    }
    Path(path).write_text(json.dumps(doc, separators=(",", ":")))


# -- Gaussian Grouping -------------------------------------------------------------------
CLASSIFIER_SUFFIXES = (".pt", ".pth", ".safetensors", ".npz")


def is_classifier_file(path: str | Path) -> bool:
    """Whether a labels path holds classifier weights rather than labels (by suffix, and for
    ``.npy`` by shape: 2-D is a weight matrix)."""
    path = Path(path)
    suf = path.suffix.lower()
    if suf in CLASSIFIER_SUFFIXES:
        return True
    if suf == ".npy":
        try:
            arr = np.load(path, mmap_mode="r", allow_pickle=False)
        except (ValueError, OSError):
            return False
        return arr.ndim == 2
    return False


def read_classifier(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Gaussian Grouping classifier weights ``(weight [C, 16], bias [C])`` from a ``.pt``/``.pth``
    state dict (keys ending in ``weight``/``bias``; torch ``weights_only`` loading), a
    ``.safetensors`` or ``.npz`` file with the same keys, or a 2-D ``.npy`` ([C, 16]: no bias;
    [C, 17]: the last column is the bias)."""
    path = Path(path)
    where = str(path)
    suf = path.suffix.lower()
    tensors: dict[str, np.ndarray]
    try:
        if suf in (".pt", ".pth"):
            import torch  # heavy: only here

            obj = torch.load(path, map_location="cpu", weights_only=True)
            if not isinstance(obj, dict):
                raise UserError("expected a state dict with weight and bias", where=where)
            tensors = {k: v.detach().cpu().numpy() for k, v in obj.items() if hasattr(v, "detach")}
        elif suf == ".safetensors":
            from safetensors.numpy import load_file

            tensors = dict(load_file(str(path)))
        elif suf == ".npz":
            with np.load(path, allow_pickle=False) as z:
                tensors = {k: z[k] for k in z.files}
        elif suf == ".npy":
            arr = np.load(path, allow_pickle=False)
            if arr.ndim != 2 or arr.shape[1] not in (IDENTITY_DIM, IDENTITY_DIM + 1):
                raise UserError(
                    f"classifier .npy must be [C, {IDENTITY_DIM}] or [C, {IDENTITY_DIM + 1}], "
                    f"got {arr.shape}",
                    where=where,
                )
            w = arr[:, :IDENTITY_DIM]
            b = arr[:, IDENTITY_DIM] if arr.shape[1] > IDENTITY_DIM else np.zeros(arr.shape[0])
            return np.asarray(w, np.float64), np.asarray(b, np.float64)
        else:
            raise UserError(f"unknown classifier file type {suf!r}", where=where)
    except UserError:
        raise
    except Exception as e:  # noqa: BLE001 - any loader failure is the user's file
        msg = f"cannot read classifier weights ({type(e).__name__}: {e})"
        raise UserError(msg, where=where) from None
    wkeys = sorted(k for k in tensors if k == "weight" or k.endswith(".weight"))
    bkeys = sorted(k for k in tensors if k == "bias" or k.endswith(".bias"))
    if len(wkeys) != 1:
        raise UserError(
            f"expected exactly one 'weight' tensor, found {wkeys or 'none'}", where=where
        )
    w = np.asarray(tensors[wkeys[0]], np.float64)
    while w.ndim > 2 and w.shape[-1] == 1:  # Conv2d(16, C, 1): [C, 16, 1, 1]
        w = w[..., 0]
    if w.ndim != 2 or w.shape[1] != IDENTITY_DIM:
        raise UserError(
            f"classifier weight must be [C, {IDENTITY_DIM}], got {tuple(w.shape)}", where=where
        )
    if len(bkeys) > 1:
        raise UserError(f"expected one 'bias' tensor, found {bkeys}", where=where)
    b = np.asarray(tensors[bkeys[0]], np.float64).reshape(-1) if bkeys else np.zeros(w.shape[0])
    if b.shape != (w.shape[0],):
        raise UserError(f"classifier bias must be [{w.shape[0]}], got {b.shape}", where=where)
    return w, b


def classify_identities(features: np.ndarray, weight: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """Object id per Gaussian: ``argmax(features @ weight.T + bias)`` (ties: the lowest id).

    ``features`` [N, 16], ``weight`` [C, 16], ``bias`` [C]; returns [N] int32."""
    f = np.asarray(features, np.float64)
    w = np.asarray(weight, np.float64)
    b = np.asarray(bias, np.float64)
    assert f.ndim == 2 and w.ndim == 2 and f.shape[1] == w.shape[1] and b.shape == (w.shape[0],)
    return np.argmax(f @ w.T + b, axis=1).astype(np.int32)


def grouping_labels(ply: PlyFile, classifier: str | Path) -> Labels:
    """Labels from the PLY's ``obj_dc_0..15`` and Gaussian Grouping classifier weights."""
    names = [f"obj_dc_{i}" for i in range(IDENTITY_DIM)]
    missing = [k for k in names if k not in ply.extra]
    if missing:
        raise UserError(
            f"labels {classifier} is a Gaussian Grouping classifier but the PLY has no "
            f"{missing[0]!r} identity feature",
            where=str(ply.path),
        )
    w, b = read_classifier(classifier)
    feats = np.stack([np.asarray(ply.extra[k], np.float64) for k in names], axis=1)  # [N, 16]
    ids = classify_identities(feats, w, b)
    return Labels(ids, source=f"grouping:{Path(classifier).name}")


# -- clustering --------------------------------------------------------------------------
KMEANS_ITERS = 25


def kmeans_labels(
    points: np.ndarray, k: int, *, seed: int = 0, iters: int = KMEANS_ITERS
) -> np.ndarray:
    """Deterministic k-means++ clustering of ``points`` [N, 3] into ``min(k, N)`` clusters.

    k-means++ seeding (first centre uniformly at random, each next one with probability
    proportional to the squared distance to the nearest chosen centre) from
    ``np.random.default_rng(seed)``, then ``iters`` Lloyd iterations (stopping early when the
    assignment no longer changes); an emptied cluster takes the point farthest from its
    centre. Computed in float64. Clusters are numbered by decreasing size, ties by their
    first Gaussian, so the ids do not depend on the seeding order. Returns [N] int32."""
    x = np.asarray(points, np.float64)
    assert x.ndim == 2, "points must be [N, D]"
    n = x.shape[0]
    k = max(1, min(int(k), n))
    if n == 0:
        return np.zeros(0, np.int32)
    rng = np.random.default_rng(seed)
    centres = np.empty((k, x.shape[1]))
    centres[0] = x[rng.integers(n)]
    d2 = ((x - centres[0]) ** 2).sum(1)
    for j in range(1, k):
        total = d2.sum()
        if total <= 0:  # fewer distinct points than k: repeat a point (an empty cluster)
            centres[j] = x[rng.integers(n)]
        else:
            centres[j] = x[min(int(np.searchsorted(np.cumsum(d2), rng.random() * total)), n - 1)]
        d2 = np.minimum(d2, ((x - centres[j]) ** 2).sum(1))
    assign = np.full(n, -1)
    xx = (x**2).sum(1)
    for _ in range(iters):
        # Squared distances [N, k] without forming N x k x D.
        dist = xx[:, None] - 2 * x @ centres.T + (centres**2).sum(1)[None, :]
        new = np.argmin(dist, axis=1)
        if np.array_equal(new, assign):
            break
        assign = new
        counts = np.bincount(assign, minlength=k)
        if (counts == 0).any():
            cost = dist[np.arange(n), assign]
            for empty in np.flatnonzero(counts == 0):
                cost[counts[assign] <= 1] = -np.inf  # never empty another cluster
                far = int(np.argmax(cost))
                if not cost[far] > 0:
                    break  # every point sits on a centre: fewer distinct points than clusters
                counts[assign[far]] -= 1
                assign[far] = empty
                counts[empty] = 1
                cost[far] = -np.inf
        for d in range(x.shape[1]):
            sums = np.bincount(assign, weights=x[:, d], minlength=k)
            centres[:, d] = np.where(counts > 0, sums / np.maximum(counts, 1), centres[:, d])
    counts = np.bincount(assign, minlength=k)
    first = np.full(k, n)
    np.minimum.at(first, assign, np.arange(n))
    order = sorted(range(k), key=lambda j: (-counts[j], first[j]))
    remap = np.empty(k, np.int32)
    remap[order] = np.arange(k, dtype=np.int32)
    return remap[assign]


# -- choosing ------------------------------------------------------------------------------
def resolve_labels(
    ply: PlyFile,
    labels: str | Path | None = None,
    *,
    cluster_objects: int = 8,
    seed: int = 0,
) -> Labels:
    """Labels for ``ply``: the ``labels`` file (labels or classifier weights), else the PLY's
    ``object_id``, else a k-means++ clustering of the means (see the module docstring).

    A label file whose length differs from the PLY's Gaussian count is a one-line
    :class:`UserError` naming both files."""
    n = ply.n
    if labels:
        lp = Path(labels)
        _check_is_file(lp)
        if is_classifier_file(lp):
            return grouping_labels(ply, lp)
        lab = read_label_file(lp)
        if lab.n != n:
            raise UserError(
                f"label file {lp} has {lab.n} labels but PLY {ply.path} has {n} Gaussians"
            )
        return lab
    if ply.has_object_ids:
        return Labels(ply.gaussians.object_ids, source="ply:object_id")
    ids = kmeans_labels(ply.gaussians.means, cluster_objects, seed=seed)
    names = {j: f"cluster_{j}" for j in range(int(ids.max()) + 1 if ids.size else 0)}
    return Labels(ids, names, source=f"kmeans++(k={cluster_objects}, seed={seed})")
