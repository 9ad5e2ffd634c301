"""The tangle module: shapes, zero-copy views, equality with the CLI's files, errors, GIL."""
import json
import os
import threading

import numpy as np
import pytest

import tangle
from conftest import SEED, SPEC, run_tangle

H, W = 1200, 1920  # zivid-one-plus-l


def read_tangle_ply(path):
    """x y z (float), label (uint16), pixel (int) of a PLY written by tangle, with numpy."""
    data = open(path, "rb").read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode().splitlines()
    count = next(int(l.split()[2]) for l in header if l.startswith("element vertex"))
    types = {"float": "<f4", "ushort": "<u2", "uint16": "<u2", "uint": "<u4", "int": "<i4"}
    fields = [(l.split()[2], types[l.split()[1]]) for l in header if l.startswith("property")]
    return np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=end)


def test_arrays_have_the_sensor_shape_and_types(scene):
    assert scene.cloud.shape == (H, W, 3) and scene.cloud.dtype == np.float32
    assert scene.depth.shape == (H, W) and scene.depth.dtype == np.float32
    assert scene.depth_exact.shape == (H, W) and scene.depth_exact.dtype == np.float32
    assert scene.labels.shape == (H, W) and scene.labels.dtype == np.uint16
    assert scene.gray.shape == (H, W) and scene.gray.dtype == np.uint8
    measured = np.isfinite(scene.cloud[..., 2])
    assert 0.3 * H * W < measured.sum() < H * W
    # depth is the z of the measured points, 0 elsewhere
    assert np.array_equal(scene.depth[measured], scene.cloud[..., 2][measured])
    assert np.all(scene.depth[~measured] == 0)


def test_arrays_are_views_on_the_cpp_buffers(scene):
    cloud = scene.cloud
    assert not cloud.flags.owndata and cloud.base is not None
    assert cloud.ctypes.data == scene._points_address()
    assert np.shares_memory(cloud, scene.cloud)
    assert np.shares_memory(scene.labels, scene.labels)
    assert np.shares_memory(scene.depth, scene.depth)
    assert np.shares_memory(scene.depth_exact, scene.depth_exact)
    assert np.shares_memory(scene.gray, scene.gray)


def test_a_write_through_the_view_reaches_cpp(tmp_path):
    s = tangle.generate("paper_bin_1", seed=3)
    v, u = np.argwhere(np.isfinite(s.cloud[..., 2]))[0]
    s.cloud[v, u] = (0.01, 0.02, 0.5)
    s.write(tmp_path / "scene", pcd=False, pngs=False, glb=False)
    ply = read_tangle_ply(tmp_path / "scene" / "cloud.ply")
    row = ply[ply["pixel"] == v * W + u][0]
    assert (row["x"], row["y"], row["z"]) == pytest.approx((0.01, 0.02, 0.5), abs=1e-7)


def test_a_view_keeps_its_scene_alive():
    cloud = tangle.generate("paper_bin_1", seed=3).cloud  # the Scene object is dropped
    import gc
    gc.collect()
    assert np.isfinite(cloud[..., 2]).sum() > 0.3 * H * W


def test_files_equal_the_cli_for_the_same_spec_and_seed(scene, cli_scene_dir, tmp_path):
    scene.write(tmp_path / "py")
    for name in ["spec.json", "truth.json", "cloud.ply", "cloud.pcd", "depth.png",
                 "depth_exact.png", "labels.png", "gray.png", "scene.glb"]:
        assert (tmp_path / "py" / name).read_bytes() == (cli_scene_dir / name).read_bytes(), name


def test_arrays_equal_the_cli_files(scene, cli_scene_dir):
    ply = read_tangle_ply(cli_scene_dir / "cloud.ply")
    flat = scene.cloud.reshape(-1, 3)
    assert np.isfinite(flat[:, 2]).sum() == len(ply)
    assert np.array_equal(flat[ply["pixel"]], np.stack([ply["x"], ply["y"], ply["z"]], axis=1))
    assert np.array_equal(scene.labels.reshape(-1)[ply["pixel"]], ply["label"])
    truth = json.loads((cli_scene_dir / "truth.json").read_text())
    assert scene.truth == truth
    assert scene.truth.tubes[1].id == truth["tubes"][1]["id"] == 1
    assert scene.spec == json.loads((cli_scene_dir / "spec.json").read_text())


def test_load_scene_reads_back_what_generate_wrote(scene, cli_scene_dir):
    loaded = tangle.load_scene(cli_scene_dir)
    assert np.array_equal(loaded.cloud, scene.cloud, equal_nan=True)
    assert np.array_equal(loaded.labels, scene.labels)
    assert np.array_equal(loaded.depth, scene.depth)
    assert np.array_equal(loaded.gray, scene.gray)
    # depth_exact.png stores 0.1 mm steps: rounding error at most half a step
    assert np.max(np.abs(loaded.depth_exact - scene.depth_exact)) <= 0.5e-4 + 1e-7
    assert loaded.truth == scene.truth


def test_read_cloud_gives_the_organized_cloud(scene, cli_scene_dir):
    c = tangle.read_cloud(cli_scene_dir / "cloud.ply")
    assert c.organized and (c.height, c.width) == (H, W)
    assert np.array_equal(c.points, scene.cloud, equal_nan=True)
    measured = np.isfinite(scene.cloud[..., 2])
    assert np.array_equal(c.labels[measured], scene.labels[measured])


def test_generate_from_a_spec_dict_equals_the_named_spec(scene):
    again = tangle.generate(dict(scene.spec))
    assert np.array_equal(again.cloud, scene.cloud, equal_nan=True)


def test_perceive_and_evaluate_equal_the_cli(scene, cli_scene_dir, tmp_path):
    tubes = tangle.perceive(scene, pipeline="organized")
    assert len(tubes) == len(tubes.data.tubes) > 0
    tubes.write(tmp_path / "tubes.json")
    metrics = tangle.evaluate(scene, tubes)
    run_tangle("evaluate", cli_scene_dir, "--tubes", tmp_path / "tubes.json", "-o",
               tmp_path / "metrics.json", "-q")
    cli = json.loads((tmp_path / "metrics.json").read_text())
    cli["scene_name"] = metrics["scene_name"]  # the folder's name vs the spec's
    assert metrics == cli
    assert metrics.micro_recall == cli["micro_recall"] > 0.9
    # the CLI's perception of the same cloud finds the same tubes
    run_tangle("perceive", cli_scene_dir, "--pipeline", "organized", "-o", tmp_path / "cli.json", "-q")
    cli_tubes = json.loads((tmp_path / "cli.json").read_text())
    assert [t["cylinders"] for t in cli_tubes["tubes"]] == [t.cylinders for t in tubes.data.tubes]
    # and scoring a dict or the file is the same as scoring the object
    assert tangle.evaluate(scene, cli_tubes).correct_count == metrics.correct_count
    assert tangle.evaluate(cli_scene_dir, tmp_path / "tubes.json").micro_recall == metrics.micro_recall


def test_perceive_takes_numpy_arrays(scene):
    from_array = tangle.perceive(np.array(scene.cloud), pipeline="organized").data
    from_scene = tangle.perceive(scene, pipeline="organized").data
    assert [t.cylinders for t in from_array.tubes] == [t.cylinders for t in from_scene.tubes]


def test_render_with_the_ideal_sensor_measures_exact_depth(scene):
    ideal = tangle.render(scene.truth, sensor="ideal")
    measured = ideal.depth > 0
    assert measured.sum() > 0.9 * H * W
    assert np.array_equal(ideal.depth[measured], ideal.depth_exact[measured])
    assert ideal.truth.tubes[0].T_world_tube == scene.truth.tubes[0].T_world_tube


def test_scenes_follow_the_dataset_seeds_for_any_thread_count(tmp_path):
    one = list(tangle.scenes("paper_bin_1", 3, threads=1))  # master seed: the spec's
    two = list(tangle.scenes("paper_bin_1", 3, threads=2))
    assert len(one) == len(two) == 3
    for a, b in zip(one, two):
        assert np.array_equal(a.cloud, b.cloud, equal_nan=True)
        assert a.truth == b.truth
    run_tangle("dataset", "paper_bin_1", "--count", "2", "-o", tmp_path / "ds",
               "--outputs", "none", "--threads", "1")
    for i in range(2):
        truth = json.loads((tmp_path / "ds" / ("%06d" % i) / "truth.json").read_text())
        assert one[i].truth == truth
    assert one[0].truth.seed != one[1].truth.seed
    other = next(tangle.scenes("paper_bin_1", 1, seed=12))
    assert other.truth.seed == tangle._core._scene_seed(12, 0) != one[0].truth.seed


def cli_error(*args):
    r = run_tangle(*args, check=False)
    assert r.returncode == 2, r.stderr
    line = r.stderr.strip().splitlines()[-1]
    assert line.startswith("tangle: error: ")
    return line[len("tangle: error: "):]


def test_bad_input_raises_value_error_with_the_cli_message(tmp_path, cli_scene_dir):
    with pytest.raises(ValueError) as e:
        tangle.generate("no_such_spec")
    assert str(e.value) == cli_error("generate", "no_such_spec", "-o", tmp_path / "x")
    with pytest.raises(ValueError) as e:
        tangle.generate(SPEC, sensor="no_such_sensor")
    assert str(e.value) == cli_error("generate", SPEC, "--sensor", "no_such_sensor", "-o", tmp_path / "x")
    bad = tmp_path / "bad.json"
    bad.write_text('{"format_version": 1, "tubes": [{"cylinders": [{"radius_m": -1, '
                   '"end0": [0, 0, 1], "end1": [0, 0.1, 1]}]}]}')
    with pytest.raises(ValueError) as e:
        tangle.evaluate(cli_scene_dir, bad)
    assert "radius_m" in str(e.value)
    assert str(e.value) == cli_error("evaluate", cli_scene_dir, "--tubes", bad, "-o", tmp_path / "m.json")
    with pytest.raises(ValueError, match="units"):
        tangle.read_cloud(cli_scene_dir / "cloud.ply", units="inch")
    with pytest.raises(ValueError, match="H x W x 3 or N x 3"):
        tangle.perceive(np.zeros((10, 4)))
    with pytest.raises(ValueError, match="threads"):
        next(tangle.scenes("paper_bin_1", 1, threads=0))


def test_long_calls_release_the_gil():
    done = threading.Event()
    ticks = 0

    def work():
        tangle.generate("paper_bin_1", seed=5)
        done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        ticks += 1  # runs only while the generating thread does not hold the GIL
    t.join()
    # A generation takes > 0.2 s; a Python loop runs > 1e5 iterations in that time on any
    # machine. With the GIL held, the loop would only run in the switch intervals before
    # and after the C++ call.
    assert ticks > 100000


def test_records_read_as_attributes(scene):
    assert scene.truth.sensor.intrinsics.width == W
    with pytest.raises(AttributeError):
        scene.truth.no_such_field
