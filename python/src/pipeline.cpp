// facetween.Pipeline (the resources loaded once, and the calls over them), facetween.Face,
// facetween.Fit and facetween.PhotoFit.

#include <cmath>
#include <limits>

#include <fmt/format.h>

#include "facetween/core/error.hpp"
#include "facetween/landmarks/detector.hpp"
#include "state.hpp"

namespace facetween::python {
namespace {

using PipelinePtr = std::shared_ptr<PipelineState>;
using FitPtr = std::shared_ptr<FitState>;

/// The 68 points of `landmarks` (Python: a (68, 2) array-like), Error(usage) otherwise.
std::vector<Eigen::Vector2f> points_from_python(py::handle landmarks, const std::string& name) {
    auto array = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(landmarks);
    if (!array || array.ndim() != 2 || array.shape(1) != 2)
        fail(ErrorKind::usage, "{}: expected an (N, 2) array of pixel positions", name);
    std::vector<Eigen::Vector2f> points;
    for (py::ssize_t i = 0; i < array.shape(0); ++i)
        points.emplace_back(array.at(i, 0), array.at(i, 1));
    return points;
}

FitState fit_photos(PipelineState& pipe, const std::vector<PhotoArg>& photos,
                    const std::vector<std::vector<Eigen::Vector2f>>& given,
                    const fit::FitOptions& options, const CancelToken& cancel) {
    FitState state;
    std::vector<fit::PhotoInput> inputs;
    for (std::size_t i = 0; i < photos.size(); ++i) {
        cancel.check();
        const Image image = load_photo(photos[i]);
        if (!given.empty()) {
            inputs.push_back(fit::make_photo_input(given[i], image.width, image.height));
            state.faces_found.push_back(0);
        } else {
            const landmarks::LargestFace face =
                pipe.resources->detector().detect_largest(image, photos[i].name);
            inputs.push_back({face.landmarks, image.width, image.height});
            state.faces_found.push_back(face.faces_found);
        }
        state.landmarks.push_back(inputs.back().landmarks);
        state.names.push_back(photos[i].name);
    }
    cancel.check();
    state.fit = pipe.resources->fitter().fit(inputs, options);
    return state;
}

py::object fit(const PipelinePtr& self, const py::sequence& photos, const py::object& landmarks,
               double identity_prior, bool refine, int max_iterations, const std::string& camera,
               double focal_mm) {
    std::vector<PhotoArg> args;
    for (std::size_t i = 0; i < photos.size(); ++i)
        args.push_back(photo_arg(photos[i], fmt::format("photos[{}]", i)));
    if (args.empty())
        fail(ErrorKind::usage, "fit: give at least one photo");
    std::vector<std::vector<Eigen::Vector2f>> given;
    if (!landmarks.is_none()) {
        for (py::handle points : landmarks)
            given.push_back(points_from_python(points, fmt::format("landmarks[{}]", given.size())));
        if (given.size() != args.size())
            fail(ErrorKind::usage, "landmarks: {} given for {} photos: one per photo", given.size(),
                 args.size());
    }
    fit::FitOptions options = self->resources->fitter().options();
    options.identity_prior_weight = identity_prior;
    options.refine = refine;
    options.max_iterations = max_iterations;
    options.camera = fit::parse_camera_choice(camera);
    options.focal_35mm = focal_mm;
    auto state = std::make_shared<FitState>(run_job([&](const CancelToken& cancel) {
        return fit_photos(*self, args, given, options, cancel);
    }));
    return py::cast(state);
}

/// Both photos as the library's prepare() takes them: paths (decoded in parallel, as the job
/// does) or images.
pipeline::PairResult prepare_pair(PipelineState& pipe, const PhotoArg& a, const PhotoArg& b,
                                  const pipeline::PrepareOptions& options,
                                  const CancelToken& cancel) {
    if (a.path && b.path)
        return pipeline::prepare(*pipe.resources, {*a.path, *b.path}, options, cancel);
    std::vector<std::string> warnings;
    Image image_a = load_photo(a, &warnings);
    Image image_b = load_photo(b, &warnings);
    pipeline::PairResult pair =
        pipeline::prepare(*pipe.resources, {std::move(image_a), std::move(image_b)},
                          {a.name, b.name}, options, cancel);
    pair.warnings.insert(pair.warnings.begin(), warnings.begin(), warnings.end());
    return pair;
}

std::shared_ptr<PairState> prepare(const PipelinePtr& self, const py::object& a,
                                   const py::object& b, const py::kwargs& kwargs) {
    py::dict options_left(kwargs);
    pipeline::PrepareOptions options;
    read_prepare_options(options_left, options);
    refuse_unknown(options_left, "prepare");
    options.validate();
    const PhotoArg photo_a = photo_arg(a, "a"), photo_b = photo_arg(b, "b");
    auto state = std::make_shared<PairState>();
    state->pipeline = self;
    state->result = run_job([&](const CancelToken& cancel) {
        return prepare_pair(*self, photo_a, photo_b, options, cancel);
    });
    for (const PhotoArg* p : {&photo_a, &photo_b})
        if (p->path)
            state->photo_files.push_back(*p->path);
    return state;
}

py::object morph(const PipelinePtr& self, const py::object& a, const py::object& b,
                 const std::filesystem::path& out, const py::kwargs& kwargs) {
    py::dict options_left(kwargs);
    pipeline::MorphOptions options;
    read_prepare_options(options_left, options);
    // As on the command line: without the light stage the shading is photo unless given.
    if (!options_left.contains("shading"))
        options.render.shading = pipeline::default_shading(options.light.enabled);
    read_write_options(options_left, options);
    refuse_unknown(options_left, "morph");
    options.validate();
    const PhotoArg photo_a = photo_arg(a, "a"), photo_b = photo_arg(b, "b");
    const pipeline::MorphResult result = run_job([&](const CancelToken& cancel) {
        pipeline::Resources& resources = *self->resources;
        if (photo_a.path && photo_b.path)
            return pipeline::run_morph(resources, *photo_a.path, *photo_b.path, out, options,
                                       null_progress(), cancel);
        std::vector<std::filesystem::path> keep{resources.face_model().dir};
        for (const PhotoArg* p : {&photo_a, &photo_b})
            if (p->path)
                keep.push_back(*p->path);
        const pipeline::PairResult pair = prepare_pair(*self, photo_a, photo_b, options, cancel);
        return pipeline::write_outputs(pair, options, out, resources.face_model(), keep, cancel);
    });
    return morph_result(result);
}

py::list detect(const PipelinePtr& self, const py::object& photo, int upsample) {
    if (upsample < 0 || upsample > 4)
        fail(ErrorKind::usage, "upsample {}: expected 0..4", upsample);
    const PhotoArg arg = photo_arg(photo, "image");
    landmarks::DetectOptions options;
    options.upsample = upsample;
    const auto faces = run_job([&](const CancelToken& cancel) {
        const Image image = load_photo(arg);
        cancel.check();
        return self->resources->detector().detect(image, options);
    });
    py::list out;
    for (const landmarks::DetectedFace& face : faces)
        out.append(py::cast(face));
    return out;
}

py::tuple box_tuple(const Rect& box) {
    return py::make_tuple(box.left, box.top, box.width, box.height);
}

void bind_face(py::module_& m) {
    py::class_<landmarks::DetectedFace>(m, "Face",
                                        "One face found in a photo by Pipeline.landmarks().")
        .def_property_readonly(
            "points",
            [](const landmarks::DetectedFace& f) { return points_array(f.landmarks.points); },
            "(68, 2) float32: the ibug 68 landmarks, 0-based pixels (x right, y down; the centre "
            "of the top-left pixel is (0, 0)); row i is ibug point i + 1.")
        .def_property_readonly(
            "box", [](const landmarks::DetectedFace& f) { return box_tuple(f.landmarks.box); },
            "(left, top, width, height) of the detector's box, pixels.")
        .def_readonly("score", &landmarks::DetectedFace::score, "The detector's score.")
        .def("__repr__", [](const landmarks::DetectedFace& f) {
            const Rect& b = f.landmarks.box;
            return fmt::format(
                "<facetween.Face box=({:.0f}, {:.0f}, {:.0f}, {:.0f}) score={:.2f} "
                "points=(68, 2)>",
                b.left, b.top, b.width, b.height, f.score);
        });
}

const fit::PhotoFit& pf(py::handle self) {
    return *self.cast<const PhotoFitRef&>().fit;
}

py::array_t<float> mesh_view(const MatrixX3f& v, py::handle self) {
    return view<float>(v.data(), {v.rows(), 3}, self);
}

void bind_photo_fit(py::module_& m) {
    py::class_<PhotoFitRef>(m, "PhotoFit", R"doc(
The fit of the model to one photo: the camera, pose, expression and the meshes. The arrays are
read-only views of the fit's buffers (they keep it alive).)doc")
        .def_property_readonly(
            "pose",
            [](const PhotoFitRef& r) {
                py::dict d;
                d["yaw"] = r.fit->pose.yaw_deg;
                d["pitch"] = r.fit->pose.pitch_deg;
                d["roll"] = r.fit->pose.roll_deg;
                return d;
            },
            "{'yaw', 'pitch', 'roll'} in degrees (as report.json's pose).")
        .def_property_readonly(
            "expression",
            [](py::object self) {
                const auto& e = pf(self).expression;
                return view<float>(e.data(), {e.size()}, self);
            },
            "(E,) float32 blendshape weights (Model.expression_names: anger, disgust, fear, "
            "happiness, sadness, surprise).")
        .def_property_readonly(
            "vertices", [](py::object self) { return mesh_view(pf(self).mesh.vertices, self); },
            "(V, 3) float32: the fitted and refined mesh, model space.")
        .def_property_readonly(
            "normals", [](py::object self) { return mesh_view(pf(self).mesh.normals, self); },
            "(V, 3) float32 unit vertex normals of `vertices`.")
        .def_property_readonly(
            "model_vertices",
            [](py::object self) { return mesh_view(pf(self).model_mesh.vertices, self); },
            "(V, 3) float32: the pure model instance, before the refinement.")
        .def_property_readonly(
            "camera_rotation",
            [](const PhotoFitRef& r) {
                py::array_t<float> out({3, 3});
                for (int i = 0; i < 3; ++i)
                    for (int j = 0; j < 3; ++j)
                        out.mutable_at(i, j) = r.fit->camera.rotation(i, j);
                return out;
            },
            "(3, 3) float32 camera_from_model rotation of the photo's camera.")
        .def_property_readonly(
            "camera_translation",
            [](const PhotoFitRef& r) {
                return py::make_tuple(r.fit->camera.translation.x(), r.fit->camera.translation.y());
            },
            "(x, y) pixels.")
        .def_property_readonly(
            "camera_scale", [](const PhotoFitRef& r) { return r.fit->camera.scale; },
            "Pixels per model unit.")
        .def_property_readonly(
            "camera_model",
            [](const PhotoFitRef& r) {
                return r.fit->camera.perspective() ? "perspective" : "orthographic";
            },
            "'orthographic' (scaled orthographic) or 'perspective' (a pinhole).")
        .def_property_readonly(
            "focal_px", [](const PhotoFitRef& r) { return r.fit->camera.focal_px(); },
            "A pinhole's focal length in pixels (0 for an orthographic camera).")
        .def_property_readonly(
            "distance", [](const PhotoFitRef& r) { return r.fit->camera.distance(); },
            "A pinhole's distance to the model's origin in model units, mm (0 for an "
            "orthographic camera).")
        .def(
            "project",
            [](const PhotoFitRef& r,
               const py::array_t<float, py::array::c_style | py::array::forcecast>& points) {
                if (points.ndim() != 2 || points.shape(1) != 3)
                    throw py::value_error("project: expected an (N, 3) array of model points");
                const py::ssize_t n = points.shape(0);
                py::array_t<float> out({n, py::ssize_t(3)});
                const auto in = points.unchecked<2>();
                auto o = out.mutable_unchecked<2>();
                for (py::ssize_t i = 0; i < n; ++i) {
                    const Eigen::Vector3f q =
                        r.fit->camera.project(Eigen::Vector3f(in(i, 0), in(i, 1), in(i, 2)));
                    for (int c = 0; c < 3; ++c)
                        o(i, c) = q(c);
                }
                return out;
            },
            py::arg("points"),
            "(N, 3) float32 (pixel_x, pixel_y, depth; larger depth is closer) of (N, 3) model "
            "points through the photo's camera.")
        .def_property_readonly(
            "landmarks", [](const PhotoFitRef& r) { return points_array(r.landmarks.points); },
            "(68, 2) float32: the landmarks fitted to, 0-based pixels.")
        .def_property_readonly(
            "projected_landmarks",
            [](const PhotoFitRef& r) {
                const auto points = fit::projected_landmarks(*r.fit);
                py::array_t<float> out({static_cast<py::ssize_t>(points.size()), py::ssize_t{2}});
                for (std::size_t i = 0; i < points.size(); ++i)
                    for (int c = 0; c < 2; ++c)
                        out.mutable_at(i, c) =
                            points[i] ? (*points[i])[c] : std::numeric_limits<float>::quiet_NaN();
                return out;
            },
            "(68, 2) float32: where the model fit puts each landmark in the photo (NaN for the "
            "two without a model vertex).")
        .def_property_readonly(
            "landmark_error_px", [](const PhotoFitRef& r) { return r.fit->landmark_error_px; },
            "Mean reprojection error in pixels after the refinement.")
        .def_property_readonly(
            "nme", [](const PhotoFitRef& r) { return r.fit->nme; },
            "landmark_error_px over the outer-eye-corner distance (near 0: the refinement pins "
            "the landmarks).")
        .def_property_readonly(
            "nme_model", [](const PhotoFitRef& r) { return r.fit->nme_model; },
            "The same for the pure model fit: the informative figure.")
        .def("__repr__", [](const PhotoFitRef& r) {
            const fit::Pose& p = r.fit->pose;
            return fmt::format(
                "<facetween.PhotoFit yaw={:.1f} pitch={:.1f} roll={:.1f} "
                "nme_model={:.4f} vertices=({}, 3)>",
                p.yaw_deg, p.pitch_deg, p.roll_deg, r.fit->nme_model, r.fit->mesh.vertices.rows());
        });
}

void bind_fit(py::module_& m) {
    py::class_<FitState, FitPtr>(m, "Fit", R"doc(
The joint fit of Pipeline.fit(): one identity for all photos, a PhotoFit per photo.)doc")
        .def_property_readonly(
            "identity",
            [](py::object self) {
                const auto& id = self.cast<FitState&>().fit.identity;
                return view<float>(id.data(), {id.size()}, self);
            },
            "(K,) float32 shape coefficients in standard deviations (63 for the SFM), shared.")
        .def_property_readonly(
            "photos",
            [](const FitPtr& self) {
                py::list out;
                for (std::size_t i = 0; i < self->fit.photos.size(); ++i)
                    out.append(photo_fit({{self, &self->fit.photos[i]}, self->landmarks[i]}));
                return out;
            },
            "One PhotoFit per photo, in order.")
        .def_readonly("names", &FitState::names, "The photos' paths (or 'photos[i]' for arrays).")
        .def_readonly("faces_found", &FitState::faces_found,
                      "Faces found in each photo (0 where landmarks were given).")
        .def_property_readonly(
            "iterations", [](const FitState& s) { return s.fit.iterations; },
            "Solver iterations run.")
        .def("__repr__", [](const FitState& s) {
            std::string nme;
            for (const auto& p : s.fit.photos)
                nme += fmt::format("{}{:.4f}", nme.empty() ? "" : ", ", p.nme_model);
            return fmt::format(
                "<facetween.Fit {} photos, identity ({},), nme_model ({}), {} "
                "iterations>",
                s.fit.photos.size(), s.fit.identity.size(), nme, s.fit.iterations);
        });
}

}  // namespace

py::object photo_fit(PhotoFitRef ref) {
    return py::cast(std::move(ref));
}

void bind_pipeline(py::module_& m) {
    bind_face(m);
    bind_photo_fit(m);
    bind_fit(m);
    py::class_<PipelineState, PipelinePtr>(m, "Pipeline", R"doc(
The staged pipeline: loads the landmark predictor and the face model once (about a second) and
runs any number of jobs on them, from any number of threads at once (the GIL is released while
they run; Ctrl-C stops a job at its next check point and raises KeyboardInterrupt).)doc")
        .def(py::init([](std::optional<std::filesystem::path> model_dir) {
                 auto state = std::make_shared<PipelineState>();
                 py::gil_scoped_release release;
                 state->resources = std::make_unique<pipeline::Resources>(model_dir.value_or(""));
                 return state;
             }),
             py::arg("model_dir") = py::none(), R"doc(
model_dir: the Surrey Face Model folder; None looks it up like the command line ($FACETWEEN_DATA,
~/.cache/facetween/sfm, ...). ModelError when the model or the landmark predictor is missing or
corrupt.)doc")
        .def_property_readonly(
            "model", [](const PipelinePtr& self) { return model_of(self); },
            "The face model (facetween.Model) this pipeline fits.")
        .def("landmarks", &detect, py::arg("image"), py::kw_only(), py::arg("upsample") = 0,
             R"doc(
The faces in `image` (a path, or an H x W x 3 RGB / H x W grey uint8 array), largest first, each
a Face with its 68 landmarks; an empty list when there is none. upsample: 0..4 doublings before
detection (faces smaller than about 80 pixels). InputError for an unreadable file.)doc")
        .def("fit", &fit, py::arg("photos"), py::kw_only(), py::arg("landmarks") = py::none(),
             py::arg("identity_prior") = 2.0, py::arg("refine") = true,
             py::arg("max_iterations") = 30, py::arg("camera") = "auto", py::arg("focal_mm") = 0.0,
             R"doc(
The joint fit of photos of one person (paths or arrays): one identity, a pose and expression per
photo (as `facetween fit`). landmarks: one (68, 2) array per photo to use instead of detecting
them. identity_prior: the identity prior's weight (about the landmarks' noise variance in mm^2).
refine: move the landmark regions onto the landmarks. camera: "auto", "orthographic" or
"perspective" (--camera); focal_mm: every photo's lens, 35 mm equivalent (0: the photo's EXIF,
else estimated). Returns a Fit. NoFaceError, InputError, UsageError.)doc")
        .def("prepare", &prepare, py::arg("a"), py::arg("b"), R"doc(
prepare(a, b, *, identity="shared", texture_size=1024, identity_prior=2.0, refine=True,
        camera="auto", focal_mm=0) -> Pair

The first half of `facetween morph` in memory: landmarks, the joint fit and the fused textures of
photos a and b (paths or arrays). identity: "shared" (one person, two expressions) or
"separate" (one each, as in the paper). texture_size: 256..4096 texels. Raises InputError,
NoFaceError, UsageError (bad options); KeyboardInterrupt on Ctrl-C.)doc")
        .def("morph", &morph, py::arg("a"), py::arg("b"), py::arg("out"), R"doc(
morph(a, b, out, **options) -> MorphResult

The whole job of `facetween morph` into folder `out`: the options of prepare() and of Pair.write().
With two paths it is the command line's job exactly (OUT claimed first, written beside itself
and renamed into place; nothing left on failure or Ctrl-C).)doc")
        .def("__repr__", [](const PipelineState& s) {
            const model::FaceModel& fm = s.resources->face_model();
            return fmt::format("<facetween.Pipeline model='{}' ({} vertices)>", fm.dir.string(),
                               fm.model.vertex_count());
        });
}

}  // namespace facetween::python
