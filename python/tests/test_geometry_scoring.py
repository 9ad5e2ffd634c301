"""Geometry-only tubes.json: no point indices, cylinders only, mm, another copy of the cloud."""
import json

import numpy as np
import pytest

import tangle
from conftest import run_tangle

# Scored from geometry, a tube's points are only those within 3 mm of its cylinder surfaces
# (and within their extent); the organized pipeline's own indices also hold a few points
# beyond (inliers past a cylinder's end, bridge pieces). Measured on this scene
# (paper_bin_2, seed 7): 0.9852 from geometry against 0.9937, a loss of 0.0085; the
# tolerance is about twice that.
MICRO_RECALL_LOSS_TOLERANCE = 0.02


@pytest.fixture(scope="module")
def perceived(cli_scene_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("geo") / "tubes.json"
    run_tangle("perceive", cli_scene_dir, "--pipeline", "organized", "-o", out, "-q")
    return json.loads(out.read_text())


def evaluate_file(scene_dir, doc, path):
    path.write_text(json.dumps(doc))
    out = path.with_suffix(".metrics.json")
    run_tangle("evaluate", scene_dir, "--tubes", path, "-o", out, "-q")
    return json.loads(out.read_text())


def test_cylinders_only_in_mm_score_like_the_full_file(cli_scene_dir, perceived, tmp_path):
    full = evaluate_file(cli_scene_dir, perceived, tmp_path / "full.json")
    assert full["point_indices_used"] is True
    mm = {"format_version": 1, "units": "mm", "tubes": [
        {"cylinders": [{"end0": [1000 * v for v in c["end0"]],
                        "end1": [1000 * v for v in c["end1"]],
                        "radius": 1000 * c["radius_m"]} for c in t["cylinders"]]}
        for t in perceived["tubes"]]}
    geo = evaluate_file(cli_scene_dir, mm, tmp_path / "mm.json")
    assert geo["point_indices_used"] is False
    for key in ["correct_count", "partial_count", "incorrect_count", "perceived_tube_count"]:
        assert geo[key] == full[key], key
    assert full["micro_recall"] - MICRO_RECALL_LOSS_TOLERANCE < geo["micro_recall"] <= full["micro_recall"]
    assert geo["segmentation_error"] is None  # no segments, no segment count
    # centre, axis and length describe the same cylinders
    cal = {"format_version": 1, "tubes": [
        {"cylinders": [{"centre": c["centre"], "axis": c["axis"], "length_m": c["length_m"],
                        "radius_m": c["radius_m"]} for c in t["cylinders"]]}
        for t in perceived["tubes"]]}
    assert evaluate_file(cli_scene_dir, cal, tmp_path / "cal.json")["correct_count"] == full["correct_count"]


def test_tubes_perceived_on_another_copy_of_the_cloud_are_scored(cli_scene_dir, perceived, tmp_path):
    # As a new user does it: the scene's points written (as Open3D would) as an unorganized
    # ASCII PLY in millimetres, perceived, then scored against the scene.
    cloud = tangle.read_cloud(cli_scene_dir / "cloud.ply")
    pts = cloud.points.reshape(-1, 3)
    pts = 1000.0 * pts[np.isfinite(pts[:, 2])]
    copy = tmp_path / "copy.ply"
    with open(copy, "w") as f:
        f.write("ply\nformat ascii 1.0\nelement vertex %d\nproperty double x\nproperty double y\n"
                "property double z\nend_header\n" % len(pts))
        np.savetxt(f, pts, fmt="%.3f")
    run_tangle("perceive", copy, "--units", "mm", "--pipeline", "paper", "-o", tmp_path / "t.json", "-q")
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["point_indices_refer_to"] == "input_points"
    m = evaluate_file(cli_scene_dir, doc, tmp_path / "t.json")
    assert m["point_indices_used"] is False
    assert m["perceived_tube_count"] == len(doc["tubes"]) > 0
    # The paper pipeline on the copy is the paper pipeline on the scene: same tubes found.
    run_tangle("perceive", cli_scene_dir, "--pipeline", "paper", "-o", tmp_path / "p.json", "-q")
    own = evaluate_file(cli_scene_dir, json.loads((tmp_path / "p.json").read_text()), tmp_path / "p.json")
    assert m["correct_count"] + m["partial_count"] >= own["correct_count"] + own["partial_count"] - 1


def test_wrong_units_are_refused(cli_scene_dir, perceived, tmp_path):
    wrong = {"format_version": 1, "units": "m", "tubes": [
        {"cylinders": [{"end0": [1000 * v for v in c["end0"]], "end1": [1000 * v for v in c["end1"]],
                        "radius_m": c["radius_m"]} for c in t["cylinders"]]}
        for t in perceived["tubes"]]}
    (tmp_path / "wrong.json").write_text(json.dumps(wrong))
    r = run_tangle("evaluate", cli_scene_dir, "--tubes", tmp_path / "wrong.json", "-o",
                   tmp_path / "m.json", check=False)
    assert r.returncode == 2
    assert "units" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "m.json").exists()


@pytest.mark.parametrize("doc,field", [
    ({"format_version": 1, "units": "inch", "tubes": []}, "/units"),
    ({"format_version": 1, "point_indices_refer_to": "voxels", "tubes": []}, "/point_indices_refer_to"),
    ({"format_version": 1, "tubes": [{"cylinders": [{"radius_m": 0.01, "end0": [0, 0, 1]}]}]},
     "/tubes/0/cylinders/0"),
    ({"format_version": 1, "tubes": [{"cylinders": [{"radius_m": 0.01, "centre": [0, 0, 1],
                                                     "axis": [0, 0, 2], "length_m": 0.1}]}]},
     "/tubes/0/cylinders/0/axis"),
])
def test_malformed_files_name_the_field(cli_scene_dir, tmp_path, doc, field):
    (tmp_path / "bad.json").write_text(json.dumps(doc))
    r = run_tangle("evaluate", cli_scene_dir, "--tubes", tmp_path / "bad.json", "-o",
                   tmp_path / "m.json", check=False)
    assert r.returncode == 2 and field in r.stderr, r.stderr
