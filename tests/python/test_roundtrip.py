"""The package against the command line on London pair 001: the same identity, the same mesh at
t = 0.5 (within 1e-5) and the same texture (within 1 grey level); Pair.write() writes the files
`facetween morph` writes."""

import json

import numpy as np
import pytest

import facetween as ft
from conftest import run_cli


def read_obj_vertices(path):
    rows = [line.split()[1:4] for line in path.read_text().splitlines() if line.startswith("v ")]
    return np.array(rows, dtype=np.float64)


@pytest.fixture(scope="module")
def cli_out(cli, london, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "out"
    # Pair.frame's texture is the photo texture: the command line's OBJ textures are that with
    # --shading photo (with relit or studio they are the albedo).
    done = run_cli(cli, "morph", *london, "-o", out, "--no-video", "--no-gif", "--shading", "photo",
                   "-q")
    assert done.returncode == 0, done.stderr
    return out


def test_same_identity_mesh_and_texture(pair, cli_out):
    report = json.loads((cli_out / "report.json").read_text())
    np.testing.assert_allclose(pair.photos[0].identity, report["identity"], atol=1e-6)
    for i in range(2):
        np.testing.assert_allclose(pair.photos[i].fit.expression, report["inputs"][i]["expression"],
                                   atol=1e-6)
    frame = pair.frame(0.5)
    obj = read_obj_vertices(cli_out / "meshes" / "t0.5.obj")
    assert obj.shape == frame.vertices.shape
    np.testing.assert_allclose(frame.vertices, obj, atol=1e-5, rtol=0)
    png = ft.read_image(cli_out / "meshes" / "textures" / "t0.5.png")
    assert png.shape == frame.texture.shape
    assert np.abs(png.astype(int) - frame.texture.astype(int)).max() <= 1


def test_write_gives_the_cli_files(pair, cli_out, tmp_path):
    result = pair.write(tmp_path / "out", video=False, gif=False, shading="photo")
    assert result.out == tmp_path / "out"
    listed = {str(p.relative_to(cli_out)) for p in cli_out.rglob("*") if p.is_file()}
    written = {str(p.relative_to(result.out)) for p in result.out.rglob("*") if p.is_file()}
    assert written == listed
    assert set(result.files) <= written
    ours = json.loads((result.out / "report.json").read_text())
    theirs = json.loads((cli_out / "report.json").read_text())
    for report in (ours, theirs):
        report.pop("timings_ms")
        report.pop("version", None)
    for report in (ours, theirs):  # the photos' paths as given
        for entry in report["inputs"]:
            entry.pop("path")
    assert ours == theirs
    for name in ("sheet.png", "meshes/t0.5.obj", "meshes/textures/t0.5.png", "morph.glb"):
        assert (result.out / name).read_bytes() == (cli_out / name).read_bytes(), name


def test_morph_in_one_call(london, tmp_path):
    result = ft.morph(*london, tmp_path / "job", frames=4, size=128, video=False, gif=False,
                      meshes=False, texture_size=256)
    assert (tmp_path / "job" / "report.json").is_file()
    assert "sheet.png" in result.files and result.coverage > 0.5
    with pytest.raises(ft.OutputError):
        ft.morph(*london, tmp_path / "job", frames=4)  # exists, no force


def test_morph_light_and_shading(london, tmp_path):
    small = dict(frames=4, size=128, video=False, gif=False, meshes=False, glb=False,
                 texture_size=256)
    ft.morph(*london, tmp_path / "off", light=False, **small)  # shading photo by itself
    report = json.loads((tmp_path / "off" / "report.json").read_text())
    assert "light" not in report["inputs"][0]
    assert not (tmp_path / "off" / "viewer" / "albedo_a.png").exists()
    ft.morph(*london, tmp_path / "studio", shading="studio", **small)
    report = json.loads((tmp_path / "studio" / "report.json").read_text())
    assert len(report["inputs"][0]["light"]["sh"]) == 9
    assert (tmp_path / "studio" / "viewer" / "albedo_a.png").is_file()
    with pytest.raises(ft.UsageError):
        ft.morph(*london, tmp_path / "bad", light=False, shading="relit", **small)
    with pytest.raises(ft.UsageError):
        ft.morph(*london, tmp_path / "bad", shading="flat", **small)
    # The photos' transfer: chosen (a phone's JPEG pair reads as sRGB) or given.
    assert report["inputs"][0]["light"]["transfer"] == "srgb"
    ft.morph(*london, tmp_path / "linear", transfer="linear", **small)
    report = json.loads((tmp_path / "linear" / "report.json").read_text())
    assert [p["light"]["transfer"] for p in report["inputs"]] == ["linear", "linear"]
    with pytest.raises(ft.UsageError):
        ft.morph(*london, tmp_path / "bad", transfer="gamma", **small)
