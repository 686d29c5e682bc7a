"""Arrays' shapes, dtypes and strides, zero-copy views, lifetimes, inputs, repr and help."""

import gc
import pydoc
import re

import numpy as np
import pytest

import facetween as ft
from conftest import run_cli


def data_pointer(array):
    return array.__array_interface__["data"][0]


def test_version_matches_the_cli(cli):
    out = run_cli(cli, "--version")
    assert out.returncode == 0, out.stderr
    number = re.match(r"facetween (\S+) \(git (\S+)\)", out.stdout.strip())
    assert number, out.stdout
    assert ft.__version__ == number.group(1)
    assert ft.git_revision == number.group(2)


def test_frame_arrays_shapes_dtypes_strides(pair):
    f = pair.frame(0.5)
    v = pair.vertex_count
    # The model's vertices, then the eyes' and the mouth's.
    names = [p["name"] for p in pair.parts]
    assert names == ["eye_right", "lids_right", "eye_left", "lids_left", "mouth",
                     "teeth_upper", "teeth_lower", "tongue"]
    assert pair.parts[0]["vertices"][0] == 3448
    assert v == 3448 + sum(p["vertices"][1] for p in pair.parts)
    for array in (f.vertices, f.normals):
        assert array.shape == (v, 3) and array.dtype == np.float32
        assert array.strides == (12, 4) and array.flags["C_CONTIGUOUS"]
    s = pair.texture_a.shape[0]
    assert f.texture.shape == (s, s, 3) and f.texture.dtype == np.uint8
    assert f.texture.strides == (3 * s, 3, 1)
    assert np.allclose(np.linalg.norm(f.normals, axis=1), 1, atol=1e-4)
    assert f.t == 0.5


def test_pair_arrays(pair):
    v = pair.vertex_count
    assert pair.vertices_a.shape == (v, 3) and pair.vertices_b.dtype == np.float32
    assert pair.triangles.dtype == np.int32 and pair.triangles.shape[1] == 3
    assert pair.triangles.min() == 0 and pair.triangles.max() == v - 1
    assert pair.uvs.shape == (v, 2)
    assert pair.mouth_cap.shape[1] == 3 and len(pair.mouth_cap) > 0
    assert pair.texture_a.shape == (1024, 1024, 3)
    photo = pair.photos[0]
    assert photo.image.ndim == 3 and photo.image.dtype == np.uint8
    assert photo.landmarks.shape == (68, 2) and photo.faces_found == 1
    assert photo.identity.shape == (63,)
    np.testing.assert_array_equal(pair.photos[0].identity, pair.photos[1].identity)  # shared
    fit = photo.fit
    assert fit.expression.shape == (6,) and fit.vertices.shape == (3448, 3)  # the model's
    drawn = pair.drawn_triangles
    assert drawn.shape[1] == 3 and drawn.max() == v - 1 and drawn.flags["OWNDATA"]
    assert fit.camera_rotation.shape == (3, 3) and fit.camera_model == "orthographic"
    projected = fit.project(fit.model_vertices[:5])
    assert projected.shape == (5, 3) and np.all(np.isfinite(projected))
    assert np.isnan(fit.projected_landmarks).any(axis=1).sum() == 2
    assert 0 < fit.nme_model < 0.05
    assert set(pair.timings) >= {"load", "detect", "fit", "texture"}


def test_frames_at_the_ends_are_the_end_meshes(pair):
    np.testing.assert_allclose(pair.frame(0.0).vertices, pair.vertices_a, atol=1e-6)
    np.testing.assert_allclose(pair.frame(1.0).vertices, pair.vertices_b, atol=1e-6)
    half = pair.frame(0.5, texture=False)
    assert half.texture is None
    np.testing.assert_allclose(half.vertices, 0.5 * (pair.vertices_a + pair.vertices_b), atol=1e-5)


def test_views_are_zero_copy_and_read_only(pair):
    # Two accesses see the same buffer: the arrays are views, not copies.
    assert data_pointer(pair.vertices_a) == data_pointer(pair.vertices_a)
    assert data_pointer(pair.texture_a) == data_pointer(pair.texture_a)
    assert data_pointer(pair.photos[0].fit.vertices) == data_pointer(pair.photos[0].fit.vertices)
    assert not pair.vertices_a.flags["OWNDATA"]
    with pytest.raises(ValueError):
        pair.vertices_a[0, 0] = 1.0
    f = pair.frame(0.25)
    assert data_pointer(f.vertices) == data_pointer(f.vertices)
    assert data_pointer(f.texture) == data_pointer(f.texture)


def test_frame_reuse_allocates_nothing(pair):
    f = pair.frame(0.0)
    vertices, normals, texture = f.vertices, f.normals, f.texture
    pointers = [data_pointer(a) for a in (vertices, normals, texture)]
    for t in np.linspace(0, 1, 7):
        g = pair.frame(float(t), out=f)
        assert g is f
        assert [data_pointer(a) for a in (f.vertices, f.normals, f.texture)] == pointers
    # The arrays taken before see the new frame (t = 1): they are the frame's buffers.
    np.testing.assert_allclose(vertices, pair.vertices_b, atol=1e-6)


def test_frame_of_another_pair_is_refused(pair, pipe, london):
    small = pipe.prepare(*london, texture_size=256)
    f = small.frame(0.5)
    with pytest.raises(ft.UsageError, match="another pair"):
        pair.frame(0.5, out=f)


def test_arrays_outlive_their_pair(pipe, london):
    p = pipe.prepare(*london, texture_size=256)
    frame = p.frame(0.5)
    vertices, texture = frame.vertices, frame.texture
    a, tex_a, fit_vertices = p.vertices_a, p.texture_a, p.photos[1].fit.vertices
    expected = [x.copy() for x in (vertices, texture, a, tex_a, fit_vertices)]
    del p, frame
    gc.collect()
    junk = [np.full((256, 256, 3), 7, np.uint8) for _ in range(20)]  # reuse freed memory, if any
    for got, want in zip((vertices, texture, a, tex_a, fit_vertices), expected):
        np.testing.assert_array_equal(got, want)
    del junk


def test_model_topology(pipe):
    model = pipe.model
    assert model.vertex_count == 3448
    assert model.faces.shape == (6736, 3) and model.faces.dtype == np.int32
    assert model.uvs.shape == (3448, 2) and model.mean.shape == (3448, 3)
    assert model.landmark_vertices.shape[1] == 2
    assert model.expression_names[3] == "happiness"
    assert model.blendshapes.shape == (6, 3448, 3)
    assert model.identity_basis.shape == (63, 3448, 3)
    assert model.blendshapes.flags["C_CONTIGUOUS"]
    alone = ft.Model()
    np.testing.assert_array_equal(alone.faces, model.faces)
    assert "3448 vertices" in repr(alone)


def test_inputs_paths_arrays_grey_and_views(pipe, london):
    from_path = pipe.landmarks(london[0])
    image = ft.read_image(london[0])
    assert image.dtype == np.uint8 and image.ndim == 3
    from_array = pipe.landmarks(image)
    assert len(from_path) == len(from_array) == 1
    np.testing.assert_allclose(from_path[0].points, from_array[0].points)
    assert from_path[0].points.shape == (68, 2)
    # A BGR view (negative stride) is made contiguous; a grey image is accepted.
    bgr = image[:, :, ::-1]
    assert len(pipe.landmarks(np.ascontiguousarray(bgr[:, :, ::-1]))) == 1
    assert len(pipe.landmarks(bgr[:, :, ::-1])) == 1
    grey = image.mean(axis=2).astype(np.uint8)
    assert len(pipe.landmarks(grey)) == 1
    with pytest.raises(ft.UsageError, match="uint8"):
        pipe.landmarks(image.astype(np.float32))
    with pytest.raises(ft.UsageError, match="shape"):
        pipe.landmarks(np.zeros((10, 10, 4), np.uint8))
    with pytest.raises(TypeError):
        pipe.landmarks(42)


def test_prepare_from_arrays_matches_paths(pipe, pair, london):
    p = pipe.prepare(ft.read_image(london[0]), ft.read_image(london[1]))
    np.testing.assert_array_equal(p.vertices_a, pair.vertices_a)
    np.testing.assert_array_equal(p.texture_b, pair.texture_b)
    assert p.photos[0].name == "a"


def test_fit(pipe, london, pair):
    fit = pipe.fit(list(london))
    assert fit.identity.shape == (63,) and len(fit.photos) == 2
    np.testing.assert_allclose(fit.identity, pair.photos[0].identity, atol=1e-6)
    assert set(fit.photos[1].pose) == {"yaw", "pitch", "roll"}
    given = pipe.fit([london[0]], landmarks=[pair.photos[0].landmarks])
    assert given.faces_found == [0]


def test_fit_cameras(pipe, shared):
    close = shared / "faces" / "distance" / "stim_zoom_30cm.jpg"
    if not close.is_file():
        pytest.fail(f"test data missing: {close}")
    photo = pipe.fit([close]).photos[0]  # camera="auto": a phone at about 30 cm
    assert photo.camera_model == "perspective"
    assert 150 < photo.distance < 350 and photo.focal_px > 0
    # The pinhole's projection is the one the fit scored: the model's landmarks through it.
    marks = photo.projected_landmarks
    rows = ~np.isnan(marks).any(axis=1)
    assert rows.sum() == 66
    ortho = pipe.fit([close], camera="orthographic").photos[0]
    assert ortho.camera_model == "orthographic" and ortho.focal_px == 0
    given = pipe.fit([close], camera="perspective", focal_mm=26).photos[0]
    assert given.camera_model == "perspective"
    assert given.focal_px == pytest.approx(26 * np.hypot(1152, 1536) / 43.2666, rel=1e-4)
    with pytest.raises(ft.UsageError, match="camera"):
        pipe.fit([close], camera="fisheye")


def test_render(pair):
    img = pair.render(0.5, view="side", size=128)
    assert img.shape == (128, 128, 3) and img.dtype == np.uint8
    assert img.flags["OWNDATA"] is False and img.flags["WRITEABLE"]
    front = pair.render(0.5, size=128)
    assert np.abs(front.astype(int) - img.astype(int)).mean() > 1  # another view
    assert pair.render(0.0, view=(30, 10), size=64).shape == (64, 64, 3)
    # The shading asked for: the photos' textures under Phong differ from the relit albedo.
    photo_shaded = pair.render(0.5, size=128, shading="photo")
    assert np.abs(front.astype(int) - photo_shaded.astype(int)).mean() > 0.2
    with pytest.raises(ft.UsageError, match="shading"):
        pair.render(0.5, shading="glossy")


def test_render_in_photo(pair):
    # The face in photo A (London 001 is square), the room kept as the face moves.
    at_0 = pair.render(0.0, view="photo", size=256)
    assert at_0.shape == (256, 256, 3)
    at_1 = pair.render(1.0, view="photo", size=256)
    assert np.abs(at_1.astype(int) - at_0.astype(int)).mean() > 0.2  # the expression moved
    assert np.array_equal(at_1[:40, :40], at_0[:40, :40])  # the room did not
    on_b = pair.render(1.0, view="photo", size=256, photo="b")
    assert on_b.shape == (256, 256, 3)
    with pytest.raises(ft.UsageError, match="photo"):
        pair.render(0.5, view="photo", photo="c")


def test_repr_and_help(pair, pipe):
    assert "london_001_neutral.jpg" in repr(pair)
    assert f"vertices={pair.vertex_count}" in repr(pair)
    assert "t=0.500" in repr(pair.frame(0.5))
    assert "nme_model" in repr(pair.photos[0].fit)
    assert "Pipeline" in repr(pipe)
    text = pydoc.render_doc(ft, renderer=pydoc.plaintext)
    for word in ("Pipeline", "prepare", "KeyboardInterrupt", "NoFaceError", "frame"):
        assert word in text
    assert ft.Pair.write.__doc__ and "force" in ft.Pair.write.__doc__


def test_stub_matches_the_module():
    """Every class, function and member the .pyi stub declares exists (the stub does not
    drift), and every public class of the module is in the stub."""
    import ast
    from pathlib import Path

    stub = ast.parse((Path(ft.__file__).parent / "__init__.pyi").read_text())
    declared = set()
    for node in stub.body:
        if isinstance(node, ast.ClassDef):
            declared.add(node.name)
            cls = getattr(ft, node.name)
            for member in node.body:
                if isinstance(member, ast.FunctionDef) and member.name != "__init__":
                    assert hasattr(cls, member.name), f"{node.name}.{member.name}"
        elif isinstance(node, ast.FunctionDef):
            declared.add(node.name)
            assert callable(getattr(ft, node.name)), node.name
    public = {name for name in ft.__all__ if isinstance(getattr(ft, name), type)}
    assert public <= declared, public - declared
