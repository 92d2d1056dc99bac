"""sculptor.Model: loading, the forward pass against `sculptor forward` and the numpy reference of
the official layer, batching, argument handling, zero-copy results and error messages."""
import json
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

import sculptor

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "reference"))
import official_forward  # noqa: E402


def random_args(rng, m, batch):
    return dict(
        betas=rng.normal(size=(batch, m.num_betas)),
        trait=rng.normal(size=(batch, m.num_traits)),
        global_orient=rng.normal(scale=0.2, size=(batch, 3)),
        jaw_pose=rng.normal(scale=0.2, size=(batch, 3)),
        jaw_transl=rng.normal(scale=2.0, size=(batch, 3)),
        transl=rng.normal(scale=10.0, size=(batch, 3)),
    )


def as_cli_params(args, batch):
    names = {"betas": "shape", "trait": "trait", "global_orient": "global_rot", "jaw_pose": "jaw_rot",
             "jaw_transl": "jaw_trans", "transl": "transl"}
    return [{names[k]: np.asarray(v[b], np.float32).tolist() for k, v in args.items()} for b in range(batch)]


def test_official_layout_file_loads_with_parts_and_sizes(small_model, official_small):
    m, (_, raw) = small_model, official_small
    assert m.num_betas == raw["skull_shape"].shape[0]
    assert m.num_traits == raw["skull_div"].shape[0]
    assert m.num_vertices == raw["template_skull"].shape[0] + raw["template_face"].shape[0]
    assert m.part_names == ["mandible", "maxilla", "face"]
    assert sum(n for _, n in m.vertex_ranges.values()) == m.num_vertices
    for part, faces in m.faces.items():
        first, count = m.vertex_ranges[part]
        assert faces.dtype == np.int32 and faces.shape[1] == 3
        assert faces.min() >= 0 and faces.max() < count
        assert m.vertex_slices[part] == slice(first, first + count)
    assert m.all_faces.shape == (sum(len(f) for f in m.faces.values()), 3)
    assert m.all_faces.max() < m.num_vertices
    assert m.v_template.shape == (m.num_vertices, 3) and m.v_template.dtype == np.float32
    assert m.shapedirs.shape == (m.num_betas, m.num_vertices, 3)
    assert m.traitdirs.shape == (m.num_traits, m.num_vertices, 3)
    assert m.lbs_weights.shape == (m.num_vertices, 2)
    assert m.joint_regressor.shape == (2, m.num_vertices)
    np.testing.assert_array_equal(m.parents, [-1, 0])
    assert "6 betas" in repr(m)


def test_model_arrays_are_read_only_views(small_model):
    t = small_model.v_template
    assert not t.flags.writeable and not t.flags.owndata
    assert np.shares_memory(t, small_model.v_template)  # the model's memory, not a copy
    with pytest.raises(ValueError):
        t[0, 0] = 1.0


def test_zero_parameters_give_the_template(small_model):
    out = small_model()
    assert out.vertices.shape == (1, small_model.num_vertices, 3) and out.vertices.dtype == np.float32
    assert out.joints.shape == (1, 2, 3) and out.joints.dtype == np.float32
    # Identity skinning scales each vertex by W0 + W1 (1 up to float32 rounding of the weights).
    np.testing.assert_allclose(out.vertices[0], small_model.v_template, rtol=0, atol=1e-4)
    np.testing.assert_array_equal(out.v_shaped[0], out.vertices[0])


def test_forward_equals_the_sculptor_command_bitwise(small_model, official_small, sculptor_bin, tmp_path):
    rng = np.random.default_rng(3)
    args = random_args(rng, small_model, 4)
    args = {k: np.asarray(v, np.float32) for k, v in args.items()}  # the JSON holds float32 values
    params = tmp_path / "params.json"
    params.write_text(json.dumps(as_cli_params(args, 4)))
    subprocess.run([sculptor_bin, "forward", "--model", str(official_small[0]), "--params", str(params),
                    "-o", str(tmp_path / "out.npz"), "--quiet"], check=True)
    ref = np.load(tmp_path / "out.npz")
    out = small_model(**args)
    np.testing.assert_array_equal(out.vertices, ref["vertices"])
    np.testing.assert_array_equal(out.joints, ref["joints"])


def test_forward_matches_the_numpy_reference_of_the_official_layer(small_model, official_small):
    rng = np.random.default_rng(5)
    args = random_args(rng, small_model, 3)
    out = small_model(**args)
    for b, p in enumerate(as_cli_params(args, 3)):
        v, j = official_forward.forward(official_small[1], p)
        # The tolerance of tests/reference/compare_forward.py (float32 against float64).
        assert np.abs(out.vertices[b] - v).max() <= 5e-4
        assert np.abs(out.joints[b] - j).max() <= 5e-4


def test_a_batch_equals_single_evaluations(small_model):
    rng = np.random.default_rng(7)
    args = random_args(rng, small_model, 5)
    batch = small_model(**args)
    assert batch.batch_size == 5
    for b in range(5):
        one = small_model(**{k: v[b] for k, v in args.items()})  # 1-D arguments: B = 1
        # Batch 1 streams the bases (GEMV) where a batch runs blocked GEMMs, so float32 sums
        # differ in the last bits: measured 1.9e-6 mm; bound 1e-5 mm.
        np.testing.assert_allclose(one.vertices[0], batch.vertices[b], rtol=0, atol=1e-5)
        np.testing.assert_allclose(one.joints[0], batch.joints[b], rtol=0, atol=1e-5)


def test_threads_do_not_change_the_result(small_model):
    args = random_args(np.random.default_rng(8), small_model, 6)
    np.testing.assert_array_equal(small_model(**args, threads=1).vertices, small_model(**args, threads=2).vertices)


def test_one_row_broadcasts_and_short_rows_are_zero_padded(small_model):
    m = small_model
    out = m(betas=[[1.0, -0.5]], jaw_pose=np.zeros((3, 3)))
    assert out.batch_size == 3
    np.testing.assert_array_equal(out.vertices[0], out.vertices[2])
    padded = np.zeros((1, m.num_betas))
    padded[0, :2] = [1.0, -0.5]
    np.testing.assert_array_equal(out.betas[0], padded[0])
    np.testing.assert_array_equal(m(betas=padded).vertices[0], out.vertices[0])
    assert m(batch_size=4).vertices.shape[0] == 4
    assert m(betas=np.zeros((0, 2))).vertices.shape == (0, m.num_vertices, 3)


def test_float64_float32_and_lists_agree(small_model):
    b = np.random.default_rng(9).normal(size=(2, small_model.num_betas))
    v32 = small_model(betas=b.astype(np.float32)).vertices
    np.testing.assert_array_equal(small_model(betas=b).vertices, v32)
    np.testing.assert_array_equal(small_model(betas=b.astype(np.float32).tolist()).vertices, v32)
    np.testing.assert_array_equal(small_model(betas=np.asfortranarray(b)).vertices, v32)


def test_v_shaped_is_the_unposed_shape(small_model):
    m = small_model
    args = random_args(np.random.default_rng(10), m, 2)
    out = m(**args)
    shaped_only = m(betas=args["betas"], trait=args["trait"]).vertices
    np.testing.assert_array_equal(out.v_shaped, shaped_only)
    assert not np.allclose(out.v_shaped, out.vertices, atol=1e-3)  # the pose moved the head
    d = m.v_template + np.tensordot(np.asarray(args["betas"][0], np.float32), m.shapedirs, 1) + \
        np.tensordot(np.asarray(args["trait"][0], np.float32), m.traitdirs, 1)
    np.testing.assert_allclose(out.v_shaped[0], d, rtol=0, atol=1e-3)


def test_transl_moves_vertices_and_joints(small_model):
    base = small_model(jaw_pose=[0.2, 0, 0])
    moved = small_model(jaw_pose=[0.2, 0, 0], transl=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(moved.vertices - base.vertices, np.broadcast_to([1, 2, 3], base.vertices.shape),
                               atol=1e-4)
    np.testing.assert_allclose(moved.joints - base.joints, np.broadcast_to([1, 2, 3], base.joints.shape), atol=1e-5)


def test_results_own_the_cpp_buffers_without_copies(small_model):
    out = small_model(betas=np.ones((2, 3)))
    assert not out.vertices.flags.owndata and out.vertices.base is not None
    assert out.vertices.flags.c_contiguous and out.vertices.flags.writeable
    vertices = out.vertices
    del out
    assert np.isfinite(vertices).all()  # the buffer lives as long as an array uses it
    a, b = small_model(), small_model()
    assert not np.shares_memory(a.vertices, b.vertices)
    # Buffers are reused only once their arrays are gone: a live result is never overwritten.
    kept = small_model(betas=[[1.0]])
    before = kept.vertices.copy()
    for _ in range(4):
        small_model(betas=[[-1.0]])
    np.testing.assert_array_equal(kept.vertices, before)


def test_results_outlive_their_model(official_small):
    m = sculptor.Model(official_small[0])
    out = m(betas=[[1.0]])
    expected = out.vertices.copy()
    vertices = out.vertices
    del m, out
    import gc
    gc.collect()
    np.testing.assert_array_equal(vertices, expected)


def test_meshes_of_one_subject(small_model):
    out = small_model(betas=[[1.0]])
    meshes = out.meshes(0)
    assert list(meshes) == small_model.part_names
    first, count = small_model.vertex_ranges["face"]
    np.testing.assert_array_equal(meshes["face"].vertices, out.vertices[0, first:first + count])
    vertices, faces = meshes["face"]
    assert faces is small_model.faces["face"]


def test_concurrent_calls_from_threads(small_model):
    args = random_args(np.random.default_rng(12), small_model, 8)
    expected = small_model(**args).vertices
    results = [None] * 4

    def work(i):
        results[i] = small_model(**args).vertices

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, expected)


@pytest.mark.parametrize("kwargs, message", [
    (dict(betas=np.zeros((1, 7))), "betas: has 7 columns, the model has only 6 components"),
    (dict(trait=np.zeros(4)), "trait: has 4 columns, the model has only 3 components"),
    (dict(jaw_pose=np.zeros((2, 4))), "jaw_pose: expected shape [B, 3] or [3], got [2, 4]"),
    (dict(global_orient=np.zeros((1, 1, 3))), "global_orient: expected shape [B, 3] or [3], got [1, 1, 3]"),
    (dict(betas=np.zeros((2, 1)), transl=np.zeros((3, 3))), "transl: has 3 rows but betas has 2"),
    (dict(betas=[[np.nan]]), "betas: contains NaN or Inf (row 0, column 0)"),
    (dict(jaw_transl="open"), "jaw_transl: expected an array of numbers, got str"),
    (dict(batch_size=2, betas=np.zeros((3, 1))), "betas: has 3 rows but batch_size has 2"),
    (dict(threads=-1), "threads: is -1, expected >= 0"),
])
def test_bad_arguments_raise_invalid_argument_naming_them(small_model, kwargs, message):
    with pytest.raises(sculptor.InvalidArgument) as e:
        small_model(**kwargs)
    assert message in str(e.value)
    assert isinstance(e.value, ValueError) and isinstance(e.value, sculptor.Error)
    assert isinstance(e.value, RuntimeError)


def test_missing_and_corrupt_model_files_raise_with_the_path(tmp_path):
    missing = tmp_path / "nope.npz"
    with pytest.raises(sculptor.IoError) as e:
        sculptor.Model(missing)
    assert str(missing) in str(e.value) and isinstance(e.value, OSError)
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"PK\x03\x04 not a zip at all")
    with pytest.raises(sculptor.Error) as e:
        sculptor.Model(bad)
    assert str(bad) in str(e.value)


def test_our_npz_equals_the_official_file(small_model, official_small, sculptor_bin, tmp_path):
    npz = tmp_path / "model.npz"
    subprocess.run([sculptor_bin, "import-official", "--quiet", str(official_small[0]), "-o", str(npz)], check=True)
    m = sculptor.Model(npz)
    args = random_args(np.random.default_rng(13), m, 2)
    np.testing.assert_array_equal(m(**args).vertices, small_model(**args).vertices)


def test_landmarks_on_vertices(small_model):
    out = small_model(betas=np.ones((2, 2)))
    names, points = small_model.landmarks(out.vertices)
    assert points.shape == (2, len(names), 3)
    names1, points1 = small_model.landmarks(out.vertices[1])
    assert names1 == names
    np.testing.assert_array_equal(points1, points[1])
    with pytest.raises(sculptor.InvalidArgument, match="vertices: expected shape"):
        small_model.landmarks(np.zeros((5, 3)))
