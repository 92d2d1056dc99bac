"""sculptor.read_mesh / write_mesh / read_landmarks / write_landmarks: round trips and errors."""
import numpy as np
import pytest

import sculptor


def tetrahedron():
    v = np.array([[0, 0, 0], [10, 0, 0], [0, 10, 0], [0, 0, 10]], np.float64) + 0.125
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], np.int32)
    return v, f


@pytest.mark.parametrize("ext", ["obj", "ply", "stl"])
def test_mesh_round_trip(tmp_path, ext):
    v, f = tetrahedron()
    path = tmp_path / f"t.{ext}"
    sculptor.write_mesh(path, v, f)
    mesh = sculptor.read_mesh(path)
    vertices, faces = mesh  # unpacks like (V, F)
    assert faces.dtype == np.int32 and vertices.shape == (4, 3)
    # Binary STL stores float32 and merges corners in first-seen order: compare triangle corners.
    np.testing.assert_allclose(vertices[faces], v[f], rtol=0, atol=1e-6 if ext == "stl" else 0)
    if ext != "stl":
        np.testing.assert_array_equal(faces, f)
        np.testing.assert_array_equal(vertices, v)


def test_write_a_mesh_object_with_colors(tmp_path):
    v, f = tetrahedron()
    colors = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [9, 9, 9]], np.uint8)
    sculptor.write_mesh(tmp_path / "c.ply", sculptor.Mesh(v, f, colors=colors))
    back = sculptor.read_mesh(tmp_path / "c.ply")
    np.testing.assert_array_equal(back.colors, colors)
    assert "4 vertices, 4 faces" in repr(back)


def test_model_meshes_write_and_read_back(small_model, tmp_path):
    out = small_model(betas=[[1.0, 2.0]])
    for name, mesh in out.meshes(0).items():
        sculptor.write_mesh(tmp_path / f"{name}.ply", mesh)
        back = sculptor.read_mesh(tmp_path / f"{name}.ply")
        np.testing.assert_array_equal(back.faces, small_model.faces[name])
        np.testing.assert_array_equal(back.vertices, mesh.vertices.astype(np.float64))
    sculptor.write_mesh(tmp_path / "head.glb", out.vertices[0], small_model.all_faces)
    assert (tmp_path / "head.glb").stat().st_size > 0


def test_mesh_errors(tmp_path):
    with pytest.raises(sculptor.IoError) as e:
        sculptor.read_mesh(tmp_path / "missing.ply")
    assert "missing.ply" in str(e.value)
    bad = tmp_path / "bad.ply"
    bad.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1\n")
    with pytest.raises(sculptor.FormatError) as e:
        sculptor.read_mesh(bad)
    assert "bad.ply" in str(e.value)
    v, f = tetrahedron()
    with pytest.raises(sculptor.InvalidArgument, match=r"vertices: expected shape \[N, 3\], got \[4, 2\]"):
        sculptor.write_mesh(tmp_path / "x.ply", v[:, :2], f)
    with pytest.raises(sculptor.InvalidArgument, match=r"faces: indices must lie in \[0, 4\)"):
        sculptor.write_mesh(tmp_path / "x.ply", v, f + 1)
    with pytest.raises(sculptor.InvalidArgument, match="faces: expected an integer array"):
        sculptor.write_mesh(tmp_path / "x.ply", v, f.astype(np.float64))
    with pytest.raises(sculptor.InvalidArgument, match="x.xyz"):
        sculptor.write_mesh(tmp_path / "x.xyz", v, f)


def test_landmarks_round_trip(tmp_path):
    lm = {"menton": [1.0, -60.0, 20.0], "nasion": np.array([0.0, 30.0, 40.0])}
    for name in ("l.mrk.json", "l.json", "l.fcsv", "l.csv"):
        sculptor.write_landmarks(tmp_path / name, lm)
        back = sculptor.read_landmarks(tmp_path / name)
        assert list(back) == ["menton", "nasion"]
        for k in lm:
            np.testing.assert_allclose(back[k], lm[k], atol=1e-9)
    with pytest.raises(sculptor.InvalidArgument, match=r"landmarks\['x'\]: expected 3 coordinates"):
        sculptor.write_landmarks(tmp_path / "bad.json", {"x": [1.0, 2.0]})
