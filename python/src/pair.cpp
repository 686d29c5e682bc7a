// facetween.Pair (prepare()'s result: frames, renders, the output folder), facetween.Photo,
// facetween.Frame and facetween.MorphResult.

#include <fmt/format.h>

#include "facetween/core/error.hpp"
#include "state.hpp"

namespace facetween::python {

const pipeline::FrameEngine& PairState::engine(render::Shading shading) {
    const auto i = static_cast<std::size_t>(shading);
    std::call_once(engine_once_[i], [&] {
        engines_[i] = std::make_unique<pipeline::FrameEngine>(
            result.scene, 0, pipeline::MorphOptions{}.texture_morph, shading);
    });
    return *engines_[i];
}

namespace {

using PairPtr = std::shared_ptr<PairState>;
using FramePtr = std::shared_ptr<FrameState>;

/// A photo of a pair, a part of its PairState.
struct PhotoRef {
    std::shared_ptr<const pipeline::PhotoResult> photo;
};

py::array_t<float> mesh_view(const MatrixX3f& v, py::handle owner) {
    return view<float>(v.data(), {v.rows(), 3}, owner);
}
py::array_t<int> triangle_view(const MatrixX3i& t, py::handle owner) {
    return view<int>(t.data(), {t.rows(), 3}, owner);
}

/// pair.frame(t, out, texture): fills `out` (or a new frame) with the GIL released. A reused
/// frame must be one of this pair's (same buffers' sizes), so its arrays are never reallocated
/// under a view the caller holds.
FramePtr frame(const PairPtr& self, float t, const std::optional<FramePtr>& out, bool texture) {
    if (!(t >= 0.0f && t <= 1.0f))
        fail(ErrorKind::usage, "t {}: expected 0..1", t);
    FramePtr target = out ? *out : std::make_shared<FrameState>();
    py::gil_scoped_release release;
    const pipeline::FrameEngine& engine = self->engine();
    pipeline::Frame& f = target->frame;
    if (out) {
        const int size = engine.texture_size(pipeline::TextureDetail::full);
        if (f.vertices.rows() != engine.vertex_count() ||
            (target->textured && f.texture.width != size))
            fail(ErrorKind::usage,
                 "out: a frame of another pair ({} vertices, texture {}), expected {} and {}",
                 f.vertices.rows(), f.texture.width, engine.vertex_count(), size);
    }
    if (texture) {
        engine.frame(t, f);
        target->textured = true;
    } else {
        engine.mesh(t, f.vertices, f.normals);
    }
    target->t = t;
    return target;
}

/// The C++ side of the frame benchmark: seconds per FrameEngine::frame (or mesh) call over
/// `count` frames at t spread over [0, 1], into one reused Frame, without Python in the loop.
double time_frames(const PairPtr& self, int count, bool texture) {
    if (count < 1)
        fail(ErrorKind::usage, "count {}: expected at least 1", count);
    py::gil_scoped_release release;
    const pipeline::FrameEngine& engine = self->engine();
    pipeline::Frame frame;
    engine.frame(0.0f, frame);  // buffers allocated once, as the Python loop's out=frame
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < count; ++i) {
        const float t = float(i % 101) / 100.0f;
        if (texture)
            engine.frame(t, frame);
        else
            engine.mesh(t, frame.vertices, frame.normals);
    }
    const std::chrono::duration<double> elapsed = std::chrono::steady_clock::now() - start;
    return elapsed.count() / count;
}

py::array render(const PairPtr& self, float t, const py::object& view_arg, int size, int samples,
                 const std::optional<std::string>& shading_arg, const std::string& photo_arg) {
    if (!(t >= 0.0f && t <= 1.0f))
        fail(ErrorKind::usage, "t {}: expected 0..1", t);
    const render::View view = parse_view(view_arg);
    render::RenderOptions options = pipeline::MorphOptions{}.render;
    options.shading = shading_arg ? render::parse_shading(*shading_arg)
                                  : pipeline::default_shading(self->result.scene.has_albedo());
    options.width = options.height = size;
    options.samples = samples;
    options.validate();
    pipeline::InPhotoOptions in_photo;
    in_photo.photo = pipeline::parse_photo_choice(photo_arg);
    Image out;
    {
        py::gil_scoped_release release;
        const pipeline::FrameEngine& engine = self->engine(options.shading);
        std::lock_guard lock(self->render_mutex);
        engine.frame(t, self->render_frame);
        if (view.photo) {
            const std::array<int, 4> key{in_photo.photo, size, samples, int(options.shading)};
            if (!self->in_photo || self->in_photo_key != key) {
                self->in_photo.reset();
                self->in_photo = std::make_unique<pipeline::InPhotoView>(self->result, engine,
                                                                         in_photo, options, size);
                self->in_photo_key = key;
            }
            self->in_photo->render(self->render_frame, out);
        } else {
            render::Renderer* renderer = self->renderer.get();
            if (!renderer || renderer->options().width != size ||
                renderer->options().samples != samples ||
                renderer->options().shading != options.shading) {
                self->renderer.reset();
                self->renderer = std::make_unique<render::Renderer>(options);
                renderer = self->renderer.get();
                engine.set_topology(*renderer);
            }
            engine.render(*renderer, self->render_frame, view, out);
        }
    }
    return image_array(std::move(out));
}

py::object write(const PairPtr& self, const std::filesystem::path& out, const py::kwargs& kwargs) {
    py::dict options_left(kwargs);
    pipeline::MorphOptions options;
    static_cast<pipeline::PrepareOptions&>(options) = self->result.options;
    read_write_options(options_left, options);
    refuse_unknown(options_left, "write");
    options.validate();
    const model::FaceModel& model = self->pipeline->resources->face_model();
    std::vector<std::filesystem::path> keep = self->photo_files;
    keep.push_back(model.dir);
    const pipeline::MorphResult result = run_job([&](const CancelToken& cancel) {
        return pipeline::write_outputs(self->result, options, out, model, keep, cancel);
    });
    return morph_result(result);
}

std::string pair_repr(const PairState& s) {
    const pipeline::PairResult& r = s.result;
    return fmt::format(
        "<facetween.Pair '{}' -> '{}' identity={} vertices={} texture={} "
        "nme_model=({:.4f}, {:.4f}) coverage={:.3f}{}>",
        r.photos[0].name, r.photos[1].name, pipeline::identity_mode_name(r.options.identity),
        r.scene.a.rows(), r.scene.texture_a.width, r.photos[0].fit.nme_model,
        r.photos[1].fit.nme_model, r.texture.coverage(),
        r.warnings.empty() ? "" : fmt::format(" warnings={}", r.warnings.size()));
}

void bind_photo(py::module_& m) {
    py::class_<PhotoRef>(m, "Photo", R"doc(
One photo of a Pair through every stage: the decoded photo, the face, the landmarks, the fit.
Arrays are read-only views of the pair's buffers (they keep the pair alive).)doc")
        .def_property_readonly(
            "name", [](const PhotoRef& p) { return p.photo->name; }, "The path, or 'a' / 'b'.")
        .def_property_readonly(
            "image",
            [](py::object self) { return image_view(self.cast<PhotoRef&>().photo->photo, self); },
            "(H, W, 3) uint8 RGB as decoded (EXIF orientation applied).")
        .def_property_readonly(
            "faces_found", [](const PhotoRef& p) { return p.photo->faces_found; },
            "Faces the detector found (the largest is used).")
        .def_property_readonly(
            "landmarks", [](const PhotoRef& p) { return points_array(p.photo->landmarks.points); },
            "(68, 2) float32 landmarks, 0-based pixels.")
        .def_property_readonly(
            "uv_landmarks", [](const PhotoRef& p) { return points_array(p.photo->uv_landmarks); },
            "(68, 2) float32: the landmarks in the texture (uv in [0, 1], v down).")
        .def_property_readonly(
            "identity",
            [](py::object self) {
                const auto& id = self.cast<PhotoRef&>().photo->identity;
                return view<float>(id.data(), {id.size()}, self);
            },
            "(K,) float32: the fitted identity (the same for both photos in 'shared' mode).")
        .def_property_readonly(
            "fit",
            [](const PhotoRef& p) {
                return photo_fit({{p.photo, &p.photo->fit}, p.photo->landmarks});
            },
            "The PhotoFit: pose, expression, camera, meshes, errors.")
        .def("__repr__", [](const PhotoRef& p) {
            return fmt::format("<facetween.Photo '{}' {} x {} faces_found={} nme_model={:.4f}>",
                               p.photo->name, p.photo->photo.width, p.photo->photo.height,
                               p.photo->faces_found, p.photo->fit.nme_model);
        });
}

void bind_frame(py::module_& m) {
    py::class_<FrameState, FramePtr>(m, "Frame", R"doc(
The face at t made by Pair.frame(): vertices, normals and the morphed texture. The arrays are
views of the frame's own buffers (no copy), which Pair.frame(t, out=frame) refills in place:
they stay valid as long as any of them or the frame is referenced, also after the pair is gone.)doc")
        .def_readonly("t", &FrameState::t, "The frame's t in [0, 1].")
        .def_property_readonly(
            "vertices",
            [](py::object self) {
                return mesh_view(self.cast<FrameState&>().frame.vertices, self);
            },
            "(V, 3) float32, C-contiguous: (1 - t) a + t b, model units.")
        .def_property_readonly(
            "normals",
            [](py::object self) { return mesh_view(self.cast<FrameState&>().frame.normals, self); },
            "(V, 3) float32 unit vertex normals.")
        .def_property_readonly(
            "texture",
            [](py::object self) -> py::object {
                FrameState& f = self.cast<FrameState&>();
                if (!f.textured)
                    return py::none();
                return image_view(f.frame.texture, self);
            },
            "(S, S, 3) uint8 RGB morphed texture, or None for a frame made with texture=False.")
        .def("__repr__", [](const FrameState& f) {
            return fmt::format("<facetween.Frame t={:.3f} vertices=({}, 3) texture={}>", f.t,
                               f.frame.vertices.rows(),
                               f.textured ? fmt::format("({}, {}, 3)", f.frame.texture.height,
                                                        f.frame.texture.width)
                                          : std::string("None"));
        });
}

void bind_morph_result(py::module_& m) {
    py::class_<pipeline::MorphResult>(m, "MorphResult", "What Pair.write() / morph() wrote.")
        .def_readonly("out", &pipeline::MorphResult::out, "The output folder.")
        .def_readonly("files", &pipeline::MorphResult::files, "Files written, relative to out.")
        .def_readonly("warnings", &pipeline::MorphResult::warnings, "As in report.json.")
        .def_property_readonly(
            "nme",
            [](const pipeline::MorphResult& r) { return py::make_tuple(r.nme[0], r.nme[1]); },
            "NME of A and B after the refinement.")
        .def_property_readonly(
            "nme_model",
            [](const pipeline::MorphResult& r) {
                return py::make_tuple(r.nme_model[0], r.nme_model[1]);
            },
            "NME of the model fit alone.")
        .def_readonly("coverage", &pipeline::MorphResult::coverage, "Texture coverage.")
        .def_property_readonly(
            "timings", [](const pipeline::MorphResult& r) { return timings_dict(r.timings); },
            "Milliseconds per stage (report.json's timings_ms).")
        .def("__repr__", [](const pipeline::MorphResult& r) {
            return fmt::format(
                "<facetween.MorphResult '{}' {} files nme_model=({:.4f}, {:.4f}) "
                "coverage={:.3f} {:.0f} ms>",
                r.out.string(), r.files.size(), r.nme_model[0], r.nme_model[1], r.coverage,
                r.timings.total);
        });
}

}  // namespace

py::object morph_result(const pipeline::MorphResult& result) {
    return py::cast(result);
}

void bind_pair(py::module_& m) {
    bind_photo(m);
    bind_frame(m);
    bind_morph_result(m);
    py::class_<PairState, PairPtr>(m, "Pair", R"doc(
Two photos prepared by Pipeline.prepare(): both end meshes on one topology, the fused textures,
the fits. frame(t) and render(t) make the face at any t in memory; write() writes the output
folder of `facetween morph`. Arrays are read-only views of the pair's buffers.)doc")
        .def("frame", &frame, py::arg("t"), py::kw_only(), py::arg("out") = py::none(),
             py::arg("texture") = true, R"doc(
The face at t in [0, 1]: a Frame with vertices (V, 3), normals (V, 3) and the morphed texture
(S, S, 3). out: a Frame of this pair to refill in place (no allocation: its arrays see the new
frame); texture=False: the mesh only (faster).)doc")
        .def("_time_frames", &time_frames, py::arg("count"), py::arg("texture") = true,
             "Benchmark helper: seconds per C++ FrameEngine frame over `count` frames into one "
             "reused frame, no Python in the loop (docs/BENCHMARKS.md compares pair.frame with "
             "it).")
        .def("render", &render, py::arg("t") = 0.5f, py::kw_only(), py::arg("view") = "front",
             py::arg("size") = 512, py::arg("samples") = 4, py::arg("shading") = py::none(),
             py::arg("photo") = "a", R"doc(
The face at t rendered offscreen (OpenGL through EGL; llvmpipe without a GPU): a (size, size, 3)
uint8 RGB array. view: "front", "side" (yaw 60), a yaw in degrees or (yaw, pitch), or "photo":
the face at t in the photo itself (photo "a" or "b"; hair, ears and background kept, the
surroundings warped as the face's outline moves), size pixels high at the photo's aspect.
shading: "relit" (the default where the pair has albedos), "studio" or "photo".
InternalError when no OpenGL context can be made.)doc")
        .def("write", &write, py::arg("out"), R"doc(
write(out, *, frames=60, fps=30, size=512, views=("front", "side"), easing="linear",
      ping_pong=False, sheet_frames=11, video=True, gif=True, glb=True, meshes=True,
      force=False, shading="relit") -> MorphResult

shading: "relit" (the albedo under each photo's light), "studio" (the albedo under a neutral
light) or "photo" (the photos' textures under Phong); see the README, "Light and albedo".

The output folder of `facetween morph` (sheet.png, morph.mp4, morph.gif, morph.glb, meshes/,
overlays, viewer/, report.json): built beside itself and renamed into place, so a failure or
Ctrl-C (KeyboardInterrupt) leaves nothing. OutputError when out exists (unless force=True, and
only a folder facetween wrote) or cannot be written.)doc")
        .def_property_readonly(
            "photos",
            [](const PairPtr& self) {
                py::list out;
                for (const pipeline::PhotoResult& p : self->result.photos)
                    out.append(PhotoRef{{self, &p}});
                return out;
            },
            "[Photo a, Photo b].")
        .def_property_readonly(
            "vertices_a",
            [](py::object self) { return mesh_view(self.cast<PairState&>().result.scene.a, self); },
            "(V, 3) float32: the mesh of photo a (t = 0).")
        .def_property_readonly(
            "vertices_b",
            [](py::object self) { return mesh_view(self.cast<PairState&>().result.scene.b, self); },
            "(V, 3) float32: the mesh of photo b (t = 1).")
        .def_property_readonly(
            "triangles",
            [](py::object self) {
                return triangle_view(self.cast<PairState&>().result.scene.triangles, self);
            },
            "(F, 3) int32 triangles of both meshes: the model's skin (without the eyes' "
            "openings), then the parts'.")
        .def_property_readonly(
            "mouth_cap",
            [](py::object self) {
                return triangle_view(self.cast<PairState&>().result.scene.mouth_cap, self);
            },
            "(C, 3) int32 triangles over the mouth slit, drawn when there is no mouth part.")
        .def_property_readonly(
            "drawn_triangles",
            [](const PairState& s) {
                const MatrixX3i t = io::drawn_triangles(s.result.scene);
                py::array_t<int> out({t.rows(), Eigen::Index(3)});
                std::copy(t.data(), t.data() + t.size(), out.mutable_data());
                return out;
            },
            "(D, 3) int32, a copy: what the frames draw (the skin, the mouth cap unless there is "
            "a mouth part, the parts).")
        .def_property_readonly(
            "uvs",
            [](py::object self) {
                const auto& uv = self.cast<PairState&>().result.scene.uvs;
                return view<float>(uv.data(), {uv.rows(), 2}, self);
            },
            "(V, 2) float32 texture coordinates (v = 0 at the top).")
        .def_property_readonly(
            "texture_a",
            [](py::object self) {
                return image_view(self.cast<PairState&>().result.scene.texture_a, self);
            },
            "(S, S, 3) uint8: the fused texture of photo a.")
        .def_property_readonly(
            "texture_b",
            [](py::object self) {
                return image_view(self.cast<PairState&>().result.scene.texture_b, self);
            },
            "(S, S, 3) uint8: the fused texture of photo b.")
        .def_property_readonly(
            "identity_mode",
            [](const PairState& s) {
                return pipeline::identity_mode_name(s.result.options.identity);
            },
            "'shared' or 'separate'.")
        .def_property_readonly(
            "coverage", [](const PairState& s) { return s.result.texture.coverage(); },
            "Fraction of the face's texture sampled from a photo (mean of both).")
        .def_property_readonly(
            "warnings", [](const PairState& s) { return s.result.warnings; },
            "Things to know (decoder warnings, several faces, a poor shared fit).")
        .def_property_readonly(
            "timings", [](const PairState& s) { return timings_dict(s.result.timings); },
            "Milliseconds of prepare()'s stages.")
        .def_property_readonly(
            "vertex_count", [](const PairState& s) { return s.result.scene.a.rows(); },
            "V: the model's vertices, then the parts'.")
        .def_property_readonly(
            "parts",
            [](const PairState& s) {
                py::list out;
                for (const io::ScenePart& p : s.result.scene.parts) {
                    py::dict d;
                    d["name"] = p.name;
                    d["vertices"] = py::make_tuple(p.first_vertex, p.vertex_count);
                    d["triangles"] = py::make_tuple(p.first_triangle, p.triangle_count);
                    out.append(d);
                }
                return out;
            },
            "The eyes and the mouth's interior: [{'name', 'vertices': (first, count), "
            "'triangles': (first, count)}], rows of the meshes and triangles after the model's.")
        .def("__repr__", &pair_repr);
}

}  // namespace facetween::python
