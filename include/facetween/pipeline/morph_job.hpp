#pragma once
// The whole job of `facetween morph`: two photos of one person -> landmarks, a joint fit,
// textures, the texture and mesh morph, rendered frames and every export, in one output folder.
// [paper: all sections; the joint fit and the texture fusion go beyond it.]

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "facetween/animate/easing.hpp"
#include "facetween/core/progress.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/render/framing.hpp"
#include "facetween/render/options.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::pipeline {

/// How the identity is fitted: one shared by both photos (one person, two expressions: only the
/// expression changes), or one per photo as in the paper (also morphs one person into another).
enum class IdentityMode { shared, separate };

/// "shared" | "separate", else Error(usage).
IdentityMode parse_identity_mode(const std::string& name);

struct MorphOptions {
    int frames = 60;          ///< frames of the MP4 / GIF animation, 2..10000
    int fps = 30;             ///< 1..120
    int size = 512;           ///< rendered view width and height in pixels, 64..4096
    int texture_size = 1024;  ///< texture width and height in texels, 256..4096
    animate::Easing easing = animate::Easing::linear;
    bool ping_pong = false;  ///< animation goes A -> B -> A
    /// The views of the sheet rows and of the animation (side by side), at least one.
    std::vector<render::View> views{render::front_view, render::side_view};
    int sheet_frames = 11;  ///< sheet columns, t = 0, 0.1, ..., 1 (2..21)
    bool video = true;      ///< write morph.mp4
    bool gif = true;        ///< write morph.gif
    bool glb = true;        ///< write morph.glb
    bool meshes = true;     ///< write meshes/t*.obj with .mtl and textures
    bool force = false;     ///< replace an existing OUT (only one facetween wrote: io/files.hpp)
    IdentityMode identity = IdentityMode::shared;
    /// The fit's settings for this job (Fitter::fit(photos, options): the prior weights,
    /// iterations and refine may differ from the Resources'; the options its precomputation
    /// depends on must match them, else Error(usage) naming the field).
    fit::FitOptions fit;
    /// How the sheet and the still views are rendered; width and height are taken from `size`.
    render::RenderOptions render;
    /// Multisampling of the animation frames (MP4, GIF), 1..16; the sheet uses render.samples.
    int animation_samples = 1;
    /// Throws Error(usage) naming the option that is out of range.
    void validate() const;
};

/// Everything loaded once per process and reused by every job: the landmark detector (99 MB),
/// the face model, the fitter's precomputation, the UV rasters and the symmetry map.
class Resources {
public:
    /// Loads the detector and the model from `model_dir` or the lookup of ARCHITECTURE.md when
    /// empty. Error(model) when either is missing or corrupt.
    explicit Resources(const std::filesystem::path& model_dir = {},
                       const fit::FitOptions& fit_options = {});
    ~Resources();
    const landmarks::LandmarkDetector& detector() const;
    const model::FaceModel& face_model() const;
    const fit::Fitter& fitter() const;
    /// The UV raster of the model at `size` (built on first use, then cached).
    const texture::UvRaster& uv_raster(int size);
    /// Vertex -> mirrored vertex of the model (built on first use).
    const std::vector<int>& symmetry();
    /// The model's triangles plus a cap over the mouth slit (model::hole_cap), for drawing only:
    /// without it the background shows between the lips.
    const MatrixX3i& render_triangles() const;
    /// The cap alone (the last rows of render_triangles()).
    const MatrixX3i& mouth_cap() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

/// Milliseconds spent in each stage (wall clock).
struct Timings {
    double load = 0, detect = 0, landmarks = 0, fit = 0, texture = 0, morph = 0, render = 0,
           encode = 0, total = 0;
};

/// What one job did, also written as OUT/report.json.
struct MorphResult {
    std::filesystem::path out;          ///< the output folder (in place)
    std::vector<std::string> files;     ///< files written, relative to out
    std::vector<std::string> warnings;  ///< things the user should know (also in report.json)
    double nme[2] = {0, 0};             ///< NME after refinement of A and B
    double nme_model[2] = {0, 0};       ///< NME of the model fit alone (the informative one)
    double coverage = 0;                ///< texture coverage (both photos' mean)
    Timings timings;
};

/// Runs the job on photos `a` and `b` and writes everything into `out` (written into a
/// temporary sibling folder first and renamed into place at the end, so a failed run leaves no
/// OUT behind; an existing OUT is refused unless options.force). Throws Error with the
/// documented kinds: input (a photo unreadable), no_face (a photo without a face), usage,
/// output (OUT not writable), internal (no EGL / OpenGL for rendering).
MorphResult run_morph(Resources& resources, const std::filesystem::path& a,
                      const std::filesystem::path& b, const std::filesystem::path& out,
                      const MorphOptions& options = {}, Progress& progress = null_progress());

}  // namespace facetween::pipeline
