"""Object labels: sidecar files, Gaussian Grouping classification, k-means++, choosing."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vegasim.errors import UserError
from vegasim.gaussians import Gaussians
from vegasim.scene.labels import (
    Labels,
    classify_identities,
    kmeans_labels,
    read_classifier,
    read_label_file,
    relabel_dense,
    resolve_labels,
    write_labels_json,
)
from vegasim.scene.ply import read_ply_file, write_ply


def _ply(tmp_path, n=12, ids=None, extra=None, name="a.ply"):
    rng = np.random.default_rng(0)
    q = np.tile([1.0, 0, 0, 0], (n, 1))
    g = Gaussians(rng.normal(size=(n, 3)), q, np.full((n, 3), 0.01), np.full(n, 0.5),
                  np.zeros((n, 1, 3)), np.zeros(n, np.int32) if ids is None else ids)  # fmt: skip
    write_ply(tmp_path / name, g, extra=extra, object_ids=ids is not None)
    return read_ply_file(tmp_path / name)


def test_relabel_dense_keeps_order_and_zero():
    dense, uniq = relabel_dense(np.array([7, 0, 3, 7, 3]))
    np.testing.assert_array_equal(dense, [2, 0, 1, 2, 1])
    np.testing.assert_array_equal(uniq[dense], [7, 0, 3, 7, 3])


def test_json_array_and_npy(tmp_path):
    (tmp_path / "l.json").write_text("[0, 2, 2, 1.0]")
    np.testing.assert_array_equal(read_label_file(tmp_path / "l.json").ids, [0, 2, 2, 1])
    np.save(tmp_path / "l.npy", np.array([4, 4, 1], np.int64))
    np.testing.assert_array_equal(read_label_file(tmp_path / "l.npy").ids, [4, 4, 1])
    (tmp_path / "bad.json").write_text("[0, 1.5]")
    with pytest.raises(UserError, match=r"bad\.json.*1\.5.*index 1"):
        read_label_file(tmp_path / "bad.json")
    (tmp_path / "l.txt").write_text("0 1")
    with pytest.raises(UserError, match="unknown label file type"):
        read_label_file(tmp_path / "l.txt")


def test_vegasim_labels_json_round_trip(tmp_path):
    lab = Labels(np.array([0, 1, 1, 5]), {0: "floor", 1: "cup", 5: "ball"}, {5: "dynamic"})
    write_labels_json(tmp_path / "labels.json", lab.ids, lab.object_infos())
    back = read_label_file(tmp_path / "labels.json")
    np.testing.assert_array_equal(back.ids, lab.ids)
    infos = back.object_infos()
    assert [(o.id, o.name, o.role, o.n_gaussians) for o in infos] == [
        (0, "floor", "static", 1), (1, "cup", "static", 2), (5, "ball", "dynamic", 1)]  # fmt: skip


def test_segmentation_export_names_instances(tmp_path):
    doc = {
        "dataset": {
            "task_attributes": {"categories": [{"id": 1, "name": "apple"}, {"id": 2, "name": "pear"}]},
            "samples": [{"labels": {"ground-truth": {"attributes": {
                "annotations": [{"id": 1, "category_id": 1}, {"id": 2, "category_id": 2},
                                {"id": 3, "category_id": 2}],
                "point_annotations": [0.0, 1.0, 2.0, 3.0, 3.0],
            }}}}],
        }
    }  # fmt: skip
    (tmp_path / "seg.json").write_text(json.dumps(doc))
    lab = read_label_file(tmp_path / "seg.json")
    np.testing.assert_array_equal(lab.ids, [0, 1, 2, 3, 3])
    infos = {o.id: (o.name, o.role) for o in lab.object_infos()}
    assert infos == {0: ("unlabelled", "background"), 1: ("apple", "static"),
                     2: ("pear #2", "static"), 3: ("pear #3", "static")}  # fmt: skip


def test_real_scene_labels(real_scene):
    pf = read_ply_file(real_scene / "fruit_drops_minimal.ply")
    lab = resolve_labels(pf, real_scene / "fruit_drops_minimal.labels.json")
    counts = dict(zip(*np.unique(lab.ids, return_counts=True)))
    assert counts == {0: 229, 1: 542, 2: 680, 3: 398, 4: 1038, 5: 616, 6: 396, 7: 556, 8: 266}
    infos = lab.object_infos()
    assert infos[0].name == "unlabelled" and infos[0].role == "background"
    assert infos[4].name == "Category 4" and infos[4].n_gaussians == 1038


def test_count_mismatch_names_both_files(tmp_path):
    pf = _ply(tmp_path, n=12)
    (tmp_path / "l.json").write_text(json.dumps([0] * 11))
    with pytest.raises(UserError) as e:
        resolve_labels(pf, tmp_path / "l.json")
    msg = str(e.value)
    assert "l.json" in msg and "a.ply" in msg and "11 labels" in msg and "12 Gaussians" in msg


def test_resolution_order_file_then_property_then_kmeans(tmp_path):
    with_ids = _ply(tmp_path, ids=np.repeat([3, 9], 6).astype(np.int32), name="ids.ply")
    assert resolve_labels(with_ids).source == "ply:object_id"
    np.testing.assert_array_equal(resolve_labels(with_ids).ids, np.repeat([3, 9], 6))
    (tmp_path / "l.json").write_text(json.dumps([1] * 12))
    np.testing.assert_array_equal(resolve_labels(with_ids, tmp_path / "l.json").ids, 1)
    bare = _ply(tmp_path, name="bare.ply")
    lab = resolve_labels(bare, cluster_objects=3, seed=4)
    assert lab.source.startswith("kmeans++") and len(lab.object_ids) == 3


# -- Gaussian Grouping -------------------------------------------------------------------
def test_classify_identities_is_argmax_of_linear_logits():
    rng = np.random.default_rng(0)
    f, w, b = rng.normal(size=(50, 16)), rng.normal(size=(4, 16)), rng.normal(size=4)
    ids = classify_identities(f, w, b)
    expect = [int(np.argmax([w[c] @ f[i] + b[c] for c in range(4)])) for i in range(50)]
    np.testing.assert_array_equal(ids, expect)


@pytest.mark.parametrize("kind", ["npz", "npy", "safetensors", "pt"])
def test_grouping_classifier_files(tmp_path, kind):
    rng = np.random.default_rng(1)
    n, c = 40, 5
    feats = rng.normal(size=(n, 16)).astype(np.float32)
    w = rng.normal(size=(c, 16)).astype(np.float32)
    b = rng.normal(size=c).astype(np.float32)
    path = tmp_path / f"classifier.{kind}"
    if kind == "npz":
        np.savez(path, weight=w, bias=b)
    elif kind == "npy":
        np.save(path, np.concatenate([w, b[:, None]], 1))
    elif kind == "safetensors":
        from safetensors.numpy import save_file

        save_file({"weight": w, "bias": b}, str(path))
    else:
        import torch

        conv = torch.nn.Conv2d(16, c, kernel_size=1)  # Gaussian Grouping's classifier
        with torch.no_grad():
            conv.weight.copy_(torch.from_numpy(w)[:, :, None, None])
            conv.bias.copy_(torch.from_numpy(b))
        torch.save(conv.state_dict(), path)
    wr, br = read_classifier(path)
    np.testing.assert_allclose(wr, w, rtol=1e-6)
    np.testing.assert_allclose(br, b, rtol=1e-6)
    pf = _ply(tmp_path, n=n, extra={f"obj_dc_{i}": feats[:, i] for i in range(16)})
    lab = resolve_labels(pf, path)
    np.testing.assert_array_equal(
        lab.ids, np.argmax(feats.astype(float) @ w.T.astype(float) + b, 1)
    )


def test_grouping_without_identity_features(tmp_path):
    np.savez(tmp_path / "c.npz", weight=np.ones((2, 16)), bias=np.zeros(2))
    with pytest.raises(UserError, match="obj_dc_0"):
        resolve_labels(_ply(tmp_path), tmp_path / "c.npz")
    np.savez(tmp_path / "d.npz", weight=np.ones((2, 8)))
    with pytest.raises(UserError, match=r"d\.npz.*\[C, 16\]"):
        read_classifier(tmp_path / "d.npz")


# -- k-means++ ---------------------------------------------------------------------------
def test_kmeans_recovers_separated_blobs_deterministically():
    rng = np.random.default_rng(2)
    centres = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]], float)
    sizes = [400, 300, 200, 100]
    pts = np.concatenate([c + rng.normal(scale=0.5, size=(s, 3)) for c, s in zip(centres, sizes)])
    ids = kmeans_labels(pts, 4, seed=0)
    # Numbered by decreasing size: blob i is cluster i.
    np.testing.assert_array_equal(ids, np.repeat(np.arange(4), sizes))
    for seed in (1, 2, 3):
        np.testing.assert_array_equal(kmeans_labels(pts, 4, seed=seed), ids)


def test_kmeans_degenerate_inputs():
    assert kmeans_labels(np.zeros((0, 3)), 4).shape == (0,)
    np.testing.assert_array_equal(kmeans_labels(np.ones((5, 3)), 3), 0)  # one distinct point
    ids = kmeans_labels(np.arange(3.0)[:, None].repeat(3, 1), 8)  # k > N
    assert sorted(ids.tolist()) == [0, 1, 2]
