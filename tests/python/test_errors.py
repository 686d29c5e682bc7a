"""Every exception class, each from a real bad input, with the command line's exit code."""

import numpy as np
import pytest

import facetween as ft


def test_class_tree():
    for cls, code in ((ft.InternalError, 1), (ft.UsageError, 2), (ft.InputError, 3),
                      (ft.NoFaceError, 4), (ft.ModelError, 5), (ft.OutputError, 6)):
        assert issubclass(cls, ft.Error) and cls.exit_code == code
        assert cls.__module__ == "facetween" and cls.__doc__
    assert issubclass(ft.UsageError, ValueError)


def test_input_error_missing_and_broken(pipe, london, tmp_path):
    with pytest.raises(ft.InputError, match="nonexistent.jpg"):
        pipe.prepare(tmp_path / "nonexistent.jpg", london[1])
    broken = tmp_path / "broken.jpg"
    broken.write_bytes(london[0].read_bytes()[:2000])
    with pytest.raises(ft.InputError, match="broken.jpg"):
        pipe.landmarks(broken)
    with pytest.raises(ft.InputError):
        ft.read_image(tmp_path)


def test_no_face_error(pipe, shared, london):
    mountains = shared / "faces" / "bad" / "nofaces_stim_mountains_640.jpg"
    with pytest.raises(ft.NoFaceError, match="no face found"):
        pipe.prepare(london[0], mountains)
    with pytest.raises(ft.NoFaceError):
        pipe.fit([mountains])
    assert pipe.landmarks(mountains) == []


def test_model_error(tmp_path):
    with pytest.raises(ft.ModelError, match="setup.sh"):
        ft.Pipeline(tmp_path)
    with pytest.raises(ft.ModelError):
        ft.Model(tmp_path)


def test_output_error(pair, tmp_path):
    existing = tmp_path / "mine"
    existing.mkdir()
    (existing / "notes.txt").write_text("not facetween's")
    with pytest.raises(ft.OutputError):
        pair.write(existing, frames=4, force=True)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ft.OutputError):
        pair.write(blocker / "out", frames=4)
    assert (existing / "notes.txt").read_text() == "not facetween's"


def test_usage_error(pipe, pair, london):
    with pytest.raises(ft.UsageError, match="texture_size"):
        pipe.prepare(*london, texture_size=100)
    with pytest.raises(ft.UsageError, match="identity"):
        pipe.prepare(*london, identity="both")
    with pytest.raises(ft.UsageError, match="frames"):
        pair.write("/nonexistent/never", frames=1)
    with pytest.raises(ft.UsageError):
        pair.frame(1.5)
    with pytest.raises(ft.UsageError, match="uint8"):
        pipe.landmarks(np.zeros((64, 64), np.float64))
    with pytest.raises(TypeError, match="unexpected keyword"):
        pipe.prepare(*london, texture=512)


def test_internal_error_without_opengl(pipe, london, monkeypatch):
    monkeypatch.setenv("FACETWEEN_EGL_PLATFORM", "none")
    fresh = pipe.prepare(*london, texture_size=256)
    with pytest.raises(ft.InternalError, match="EGL|OpenGL"):
        fresh.render(0.5, size=64)
