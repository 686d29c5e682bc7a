#pragma once
// The whole job of `facetween morph`: two photos of one person -> landmarks, a joint fit,
// textures, the texture and mesh morph, rendered frames and every export, in one output folder.
// It is a composition of the staged API: prepare() (pipeline/prepare.hpp) makes the PairResult
// in memory, write_outputs() renders it through the FrameEngine into OUT, make_report() is
// OUT/report.json. [paper: all sections; the joint fit and the texture fusion go beyond it.]

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "facetween/animate/easing.hpp"
#include "facetween/core/cancel.hpp"
#include "facetween/core/progress.hpp"
#include "facetween/export/gif.hpp"
#include "facetween/export/mp4.hpp"
#include "facetween/io/files.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "facetween/pipeline/in_photo.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/pipeline/resources.hpp"
#include "facetween/render/framing.hpp"
#include "facetween/render/options.hpp"

namespace facetween::pipeline {

/// The job's options: those of prepare() (identity, fit, texture size, extraction, fusion) and
/// those of the frames and the files.
/// The shading a job (or the viewer) takes when none is asked for: relit where there is the
/// light stage (albedos), photo without it.
constexpr render::Shading default_shading(bool light_stage) noexcept {
    return light_stage ? render::Shading::relit : render::Shading::photo;
}

struct MorphOptions : PrepareOptions {
    int frames = 60;  ///< frames of the MP4 / GIF animation, 2..10000
    int fps = 30;     ///< 1..120
    int size = 512;   ///< rendered view width and height in pixels, 64..4096
    animate::Easing easing = animate::Easing::linear;
    bool ping_pong = false;  ///< animation goes A -> B -> A
    /// The views of the sheet rows and of the animation (side by side), at least one.
    std::vector<render::View> views{render::front_view, render::side_view};
    int sheet_frames = 11;  ///< sheet columns, t = 0, 0.1, ..., 1 (2..21)
    bool sheet = true;      ///< write sheet.png
    bool overlays = true;   ///< write landmarks_a/b.png and fit_a/b.png
    bool video = true;      ///< write morph.mp4
    bool gif = true;        ///< write morph.gif
    bool glb = true;        ///< write morph.glb
    bool meshes = true;     ///< write meshes/t*.obj with .mtl and textures
    bool scene = true;      ///< write viewer/ (what `facetween view OUT` reads)
    bool force = false;     ///< replace an existing OUT (only one facetween wrote: io/files.hpp)
    morph::TextureMorphOptions texture_morph;
    /// How the sheet and the still views are rendered; width and height come from `size`. The
    /// job's default shading is relit (the albedo under each photo's light: the photos' look
    /// without their light applied twice); photo without the light stage.
    render::RenderOptions render{.shading = default_shading(true)};
    /// Multisampling of the animation frames (MP4, GIF), 1..16; the sheet uses render.samples.
    int animation_samples = 1;
    exporter::Mp4Options mp4;
    exporter::GifOptions gif_encoder;
    /// The photo view (render::View::photo): whose photo it is (0: A, 1: B) and how the face is
    /// composited into it.
    InPhotoOptions in_photo;

    /// Throws Error(usage) whose message names the field out of range ("frames 1: expected
    /// 2..10000"); the command line names its flags instead.
    void validate() const;
    /// `render` at size x size: the sheet's stills.
    render::RenderOptions still_render_options() const;
    /// The animation's frames: animation_samples, and no mipmaps when their texture is no larger
    /// than a view.
    render::RenderOptions animation_render_options() const;
    /// Whether the key frames t = 0, 1/(sheet_frames-1), ..., 1 are drawn: the sheet, the GLB and
    /// the meshes use them.
    bool needs_key_frames() const noexcept { return sheet || glb || meshes; }
    /// The texture size of the animation's frames: the smallest power of two at least as large
    /// as a view (about a texel per pixel), never more than texture_size.
    int animation_texture_size() const;
};

/// The names of the files a job can write, as `--outputs` lists them: report (always written),
/// sheet, overlays, mp4, gif, glb, meshes, viewer.
inline constexpr std::array<const char*, 8> output_names = {
    "report", "sheet", "overlays", "mp4", "gif", "glb", "meshes", "viewer"};

/// Sets the output switches of `options` (sheet, overlays, video, gif, glb, meshes, scene) from
/// a comma-separated list of output_names, or "all". report.json is always written (it is what
/// marks a finished output folder), so "report" alone writes only it. Throws Error(usage) naming
/// an unknown or repeated name.
void select_outputs(MorphOptions& options, const std::string& list);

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

/// Where a job may write `out`: options.force as overwrite; the photos and the model folder
/// kept (never replaced, never inside OUT).
io::OutputFolderOptions output_folder_options(const Resources& resources,
                                              const std::array<std::filesystem::path, 2>& photos,
                                              const MorphOptions& options);

/// Renders `pair` (the sheet's key frames, then the animation) and writes every output file
/// into `folder` (its temporary path; the caller commits): sheet.png, the overlays, morph.mp4,
/// morph.gif, morph.glb, meshes/, viewer/, report.json. `timings` are pair's plus the job's
/// stages so far; the render and encode times are added. Throws Error(output), Error(internal)
/// (no OpenGL), Cancelled.
MorphResult write_outputs(const PairResult& pair, const MorphOptions& options,
                          io::StagedDirectory& folder, const model::FaceModel& model,
                          const CancelToken& cancel = {}, Progress& progress = null_progress());

/// The same into folder `out`, staged and committed here (see io::StagedDirectory; `keep`: the
/// paths OUT must not be or hold, e.g. the photos).
MorphResult write_outputs(const PairResult& pair, const MorphOptions& options,
                          const std::filesystem::path& out, const model::FaceModel& model,
                          const std::vector<std::filesystem::path>& keep = {},
                          const CancelToken& cancel = {}, Progress& progress = null_progress());

/// OUT/report.json of `pair` made with `options` (format: README, "report.json"), as text.
/// `gl_renderer`: the renderer's GL_RENDERER; `timings`: the whole job's.
std::string make_report(const PairResult& pair, const MorphOptions& options,
                        const model::FaceModel& model, const Timings& timings,
                        const std::string& gl_renderer);

/// Runs the job on photos `a` and `b` and writes everything into `out` (claimed first, written
/// into a temporary sibling folder and renamed into place at the end, so a failed or cancelled
/// run leaves no OUT behind; an existing OUT is refused unless options.force). Throws Error with
/// the documented kinds: input (a photo unreadable), no_face (a photo without a face), usage,
/// output (OUT not writable), internal (no EGL / OpenGL for rendering), and Cancelled once
/// `cancel` was cancelled.
MorphResult run_morph(Resources& resources, const std::filesystem::path& a,
                      const std::filesystem::path& b, const std::filesystem::path& out,
                      const MorphOptions& options = {}, Progress& progress = null_progress(),
                      const CancelToken& cancel = {});

}  // namespace facetween::pipeline
