#pragma once
// The first half of the job, in memory: two photos of one person -> their landmarks, the joint
// fit, the fused textures and everything a frame of the morph needs (a PairResult). The second
// half (frames and files) is pipeline/frame_engine.hpp and pipeline/morph_job.hpp.
// [paper: Facial Landmark Detection, 3D Morphable Model Fitting, Texture Extraction.]

#include <array>
#include <filesystem>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/cancel.hpp"
#include "facetween/core/image.hpp"
#include "facetween/core/progress.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/pipeline/resources.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/fuse.hpp"
#include "facetween/texture/light.hpp"
#include "facetween/texture/quality.hpp"

namespace facetween::pipeline {

/// How the identity is fitted: one shared by both photos (one person, two expressions: only the
/// expression changes), or one per photo as in the paper (also morphs one person into another).
enum class IdentityMode { shared, separate };

/// "shared" | "separate", else Error(usage) naming the value.
IdentityMode parse_identity_mode(const std::string& name);
/// The name parse_identity_mode() reads.
const char* identity_mode_name(IdentityMode mode) noexcept;

/// The options of prepare(): every stage's own options, reachable from here.
struct PrepareOptions {
    IdentityMode identity = IdentityMode::shared;
    /// The fit's settings for this job (Fitter::fit(photos, options)): the prior weights,
    /// iterations and refine may differ from those the Resources were built with; the options the
    /// Fitter's precomputation depends on must match them (Error(usage) naming the field).
    fit::FitOptions fit;
    /// Texture width and height in texels, 256..4096 (extract.size is taken from here).
    int texture_size = 1024;
    texture::ExtractOptions extract;
    texture::FuseOptions fuse;
    /// Each photo's light and albedo before the fusion (texture/light.hpp); enabled by default.
    texture::LightOptions light;
    /// The parts the Surrey model lacks (pipeline/face_parts.hpp): eyeballs behind openings in
    /// the lids, and the mouth's cavity, teeth and tongue in place of the flat mouth cap.
    bool eyes = true;
    bool mouth = true;
    /// Throws Error(usage) whose message names the field ("texture_size 100: expected ...").
    void validate() const;
};

/// Milliseconds spent in each stage (wall clock).
struct Timings {
    double load = 0, detect = 0, landmarks = 0, fit = 0, texture = 0, morph = 0, render = 0,
           encode = 0, total = 0;
    /// The job's critical path: where its own thread waited on the others (the render loop for
    /// room in the encoder's queue; after the last frame, for the encoder to finish its files,
    /// then for the stills' thread) and what it spent on report.json and the folder's list.
    double wait_encoder = 0, encoder_tail = 0, stills_tail = 0, report = 0;

    /// The figures report.json's timings_ms and Python's timings hold, by their names there
    /// (`report` is not among them: report.json cannot hold the time it takes to write).
    std::array<std::pair<const char*, double>, 12> named() const {
        return {{{"load", load},
                 {"detect", detect},
                 {"landmarks", landmarks},
                 {"fit", fit},
                 {"texture", texture},
                 {"morph", morph},
                 {"render", render},
                 {"encode", encode},
                 {"total", total},
                 {"wait_encoder", wait_encoder},
                 {"encoder_tail", encoder_tail},
                 {"stills_tail", stills_tail}}};
    }
};

/// What pipeline::add_face_parts read in one photo (report.json inputs[i].eyes and .mouth).
struct PhotoParts {
    /// Per eye (right, left): how open the fitted lids are (0 closed .. 1 open), whether its
    /// iris was found in the photo, and the eyeball's gaze at this end (model space, +z ahead).
    std::array<float, 2> eye_openness{};
    std::array<bool, 2> iris_found{};
    std::array<Eigen::Vector3f, 2> gaze{Eigen::Vector3f::UnitZ(), Eigen::Vector3f::UnitZ()};
    /// The share of the inner lips' polygon that is not lip, and whether teeth show there.
    float mouth_open = 0;
    bool teeth = false;
};

/// One photo of the pair, through every stage of prepare().
struct PhotoResult {
    std::string name;   ///< the photo's path as given, for messages and the report
    Image photo;        ///< RGB, as decoded (EXIF orientation applied)
    io::LensInfo lens;  ///< what the photo's EXIF says of its lens (the fit's focal length)
    std::size_t faces_found = 0;
    Rect face_box;  ///< the face used (the largest)
    FaceLandmarks landmarks;
    fit::PhotoFit fit;
    Eigen::VectorXf identity;  ///< the fitted identity (the same for both in shared mode)
    texture::ExtractedTexture extracted;
    std::vector<Eigen::Vector2f> uv_landmarks;  ///< the landmarks in uv (the texture morph's)
    /// The photo's light (options.light.enabled), scaled to photo A's exposure for photo B.
    texture::LightEstimate light;
    /// The gain that brought this photo's albedo to photo A's (1, 1, 1 for A).
    Eigen::Vector3f albedo_gain = Eigen::Vector3f::Ones();
    PhotoParts parts;  ///< with eyes / mouth: what the photo showed of them
};

/// The texture figures of the fusion.
struct TextureFigures {
    double coverage_a = 0, coverage_b = 0, inpainted_a = 0, inpainted_b = 0;
    /// How the part of each texture no photo saw at half confidence or more looks (streaks, fine
    /// detail against the seen skin: texture/quality.hpp); of the albedos with the light stage.
    std::array<texture::FillQuality, 2> fill;
    double coverage() const noexcept { return 0.5 * (coverage_a + coverage_b); }
};

/// What prepare() made of two photos: everything the frames, the files and the report need.
struct PairResult {
    std::array<PhotoResult, 2> photos;
    PrepareOptions options;  ///< what it was made with
    /// Both end meshes, their topology with the mouth cap, the fused textures and the uv
    /// landmarks: the frame engine's input, and the viewer's.
    io::Scene scene;
    TextureFigures texture;
    std::vector<std::string> warnings;  ///< things the user should know (also in report.json)
    Timings timings;                    ///< load .. texture
};

/// The stages of prepare(), each public so that a benchmark times the very code the job runs.
/// Both photos go through a stage in parallel. Each starts with cancel.check().

/// Decodes both photos (io::load_image_with_warnings). Error(input) naming the file.
void load_photos(PairResult& pair, const std::array<std::filesystem::path, 2>& paths,
                 const CancelToken& cancel = {});
/// The faces and landmarks of both photos (the largest face of each). Error(no_face).
void find_landmarks(const Resources& resources, PairResult& pair, const CancelToken& cancel = {});
/// The fit of both photos (one identity, or one each with IdentityMode::separate), with a
/// warning when a shared identity fits badly (two different people?).
void fit_pair(const Resources& resources, PairResult& pair, const CancelToken& cancel = {});
/// Extraction, fusion and the uv landmarks; fills pair.scene, with the eyes and the mouth's
/// interior (add_face_parts) as the options ask.
void make_textures(Resources& resources, PairResult& pair, const CancelToken& cancel = {});

/// All of the stages above on photos `paths`, with timings and progress ("load", "detect",
/// "fit", "texture"). Throws Error: input (a photo unreadable), no_face, usage (bad options),
/// Cancelled once `cancel` was cancelled.
PairResult prepare(Resources& resources, const std::array<std::filesystem::path, 2>& paths,
                   const PrepareOptions& options = {}, const CancelToken& cancel = {},
                   Progress& progress = null_progress());

/// The same on photos already in memory (RGB), named `names` in messages.
PairResult prepare(Resources& resources, std::array<Image, 2> photos,
                   const std::array<std::string, 2>& names, const PrepareOptions& options = {},
                   const CancelToken& cancel = {}, Progress& progress = null_progress());

/// Lets go of what only the stages of prepare() and a caller's own inspection read: each photo's
/// extracted texture (about 7 MB at 1024 texels). write_outputs() does not need them; run_morph
/// and the batch runner call this between the two, so that they are not held beside the frames.
void release_stage_buffers(PairResult& pair);

}  // namespace facetween::pipeline
