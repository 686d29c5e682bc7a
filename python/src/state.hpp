#pragma once
// The C++ objects behind the Python classes. Each Python object holds a shared_ptr (aliasing
// into its owner where it is a part of something larger), so an array viewing a buffer keeps
// the object holding that buffer alive, and that object keeps its owner alive.

#include <array>
#include <filesystem>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "common.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/in_photo.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/pipeline/resources.hpp"
#include "facetween/render/renderer.hpp"

namespace facetween::python {

/// A Pipeline: the resources loaded once (detector, model, fitter, rasters).
struct PipelineState {
    std::unique_ptr<pipeline::Resources> resources;
};

/// A Pair: prepare()'s result, its frame engine (made on first use) and a renderer for
/// Pair.render (one render at a time).
struct PairState {
    std::shared_ptr<PipelineState> pipeline;
    pipeline::PairResult result;
    std::vector<std::filesystem::path>
        photo_files;  ///< the photos that are files (kept out of OUT)

    /// The frame engine over result.scene for `shading` (photo: the photos' textures, relit and
    /// studio: the albedos), each made on first use (thread-safe).
    const pipeline::FrameEngine& engine(render::Shading shading = render::Shading::photo);

    std::mutex render_mutex;
    std::unique_ptr<render::Renderer> renderer;
    /// Pair.render's photo view: its photo (0, 1), height, samples and shading.
    std::unique_ptr<pipeline::InPhotoView> in_photo;
    std::array<int, 4> in_photo_key{-1, -1, -1, -1};
    pipeline::Frame render_frame;

private:
    std::array<std::once_flag, 3> engine_once_;
    std::array<std::unique_ptr<pipeline::FrameEngine>, 3> engines_;
};

/// A Frame: the buffers of one frame, reused by Pair.frame(t, out=frame).
struct FrameState {
    pipeline::Frame frame;
    float t = 0;
    bool textured = false;
};

/// The per-photo extras of a fit beside fit::JointFit.
struct FitState {
    fit::JointFit fit;
    std::vector<std::string> names;
    std::vector<FaceLandmarks> landmarks;
    std::vector<std::size_t> faces_found;
};

/// One photo's fit, a part of a FitState or a PairState.
struct PhotoFitRef {
    std::shared_ptr<const fit::PhotoFit> fit;
    FaceLandmarks landmarks;
};

/// The options prepare() takes from Python keywords: identity ("shared" | "separate"),
/// texture_size, identity_prior, refine. Removes the keys it reads from `kwargs`.
void read_prepare_options(py::dict& kwargs, pipeline::PrepareOptions& options);
/// The options of the frames and files: frames, fps, size, views, easing, ping_pong,
/// sheet_frames, video, gif, glb, meshes, force. Removes the keys it reads.
void read_write_options(py::dict& kwargs, pipeline::MorphOptions& options);
/// TypeError naming the first key left in `kwargs` (not an option of `function`).
void refuse_unknown(const py::dict& kwargs, const char* function);
/// A view: "front", "side", a yaw in degrees or a (yaw, pitch) pair.
render::View parse_view(py::handle view);

/// Pipeline.model: the pipeline's face model as a facetween.Model (model.cpp).
py::object model_of(const std::shared_ptr<PipelineState>& state);
/// A facetween.PhotoFit over `fit` (pipeline.cpp).
py::object photo_fit(PhotoFitRef ref);

/// Python's view of the write's result.
py::object morph_result(const pipeline::MorphResult& result);
/// The stage timings as a dict of milliseconds.
py::dict timings_dict(const pipeline::Timings& t);

}  // namespace facetween::python
