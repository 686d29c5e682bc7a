// write_outputs: the frames of a PairResult rendered through the FrameEngine, and every file of
// OUT.

#include <algorithm>
#include <future>

#if defined(__GLIBC__)
#include <malloc.h>
#endif

#include "facetween/core/error.hpp"
#include "facetween/core/normals.hpp"
#include "facetween/export/gif.hpp"
#include "facetween/export/gltf.hpp"
#include "facetween/export/mesh_sequence.hpp"
#include "facetween/export/mp4.hpp"
#include "facetween/export/overlay.hpp"
#include "facetween/export/png.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/io/files.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/in_photo.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "frame_encoder.hpp"
#include "stage_timer.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;

namespace {

/// Frames of all views next to each other (all as high as the first, their widths may differ).
void place_side_by_side(const std::vector<Image>& views, Image& out) {
    const int h = views[0].height, c = views[0].channels;
    int w = 0;
    for (const Image& view : views)
        w += view.width;
    if (out.width != w || out.height != h || out.channels != c)
        out = Image(w, h, c);
    int x = 0;
    for (const Image& view : views) {
        for (int y = 0; y < h; ++y)
            std::copy_n(view.at(0, y), view.row_stride(), out.at(x, y));
        x += view.width;
    }
}

/// The job's frames: the engine, the renderers and the buffers of one frame, with the morph and
/// render times and the progress over every frame.
class FrameDrawer {
public:
    FrameDrawer(const PairResult& pair, const MorphOptions& options, Timings& timings,
                const CancelToken& cancel, Progress& progress)
        : options_(options),
          timings_(timings),
          cancel_(cancel),
          progress_(progress),
          animated_(options.video || options.gif),
          // The animation's frames pass by at `size` pixels: a texture much larger than the
          // rendered face only costs morph and upload time, so they get one of about that size.
          engine_(pair.scene, animated_ ? options.animation_texture_size() : 0,
                  options.texture_morph, options.render.shading),
          // The sheet's stills get the multisampled renderer; the animation frames, which pass
          // by and are encoded lossily anyway, a single-sample one without mipmaps when their
          // texture is small (see docs/BENCHMARKS.md).
          still_(options.still_render_options()),
          views_(options.views.size()),
          total_frames_(std::max(1, (options.needs_key_frames() ? options.sheet_frames : 0) +
                                        (animated_ ? options.frames : 0))) {
        engine_.set_topology(still_);
        // The views through the model's cameras, drawn together (one texture upload a frame).
        for (std::size_t v = 0; v < options.views.size(); ++v) {
            if (options.views[v].photo)
                continue;
            model_views_.push_back(options.views[v]);
            model_outputs_.push_back(&views_[v]);
        }
        const render::RenderOptions still = options.still_render_options(),
                                    animation = options.animation_render_options();
        const bool photo_view = std::any_of(options.views.begin(), options.views.end(),
                                            [](const render::View& view) { return view.photo; });
        if (animated_ &&
            (animation.samples != still.samples || animation.mipmaps != still.mipmaps)) {
            animation_ = std::make_unique<render::Renderer>(animation);
            engine_.set_topology(*animation_);
            // The photo view's animation frames with the animation's sampling too, composited
            // against its own render of the base (so its frame at the base is the photo).
            if (photo_view)
                animation_in_photo_ =
                    std::make_unique<InPhotoView>(pair, engine_, options.in_photo, animation,
                                                  options.size, TextureDetail::playback);
        }
        // The stills' photo view (its base render and photo-sized buffers) only for a job that
        // draws stills, or whose animation has the stills' sampling.
        if (photo_view && (options.needs_key_frames() || (animated_ && !animation_in_photo_)))
            in_photo_ =
                std::make_unique<InPhotoView>(pair, engine_, options.in_photo, still, options.size);
    }

    /// Every view of the frame at t into views(); `animation`: the animation's texture and
    /// renderer, else the stills'.
    void draw(float t, bool animation) {
        cancel_.check();
        Frame& frame = animation ? animation_frame_ : still_frame_;
        frame.t = t;
        {
            StageTimer timer(timings_.morph);
            engine_.texture(t, frame.texture,
                            animation ? TextureDetail::playback : TextureDetail::full);
        }
        StageTimer timer(timings_.render);
        engine_.mesh(t, frame.vertices, frame.normals);
        render::Renderer& renderer = animation && animation_ ? *animation_ : still_;
        InPhotoView* in_photo =
            animation && animation_in_photo_ ? animation_in_photo_.get() : in_photo_.get();
        for (std::size_t v = 0; v < options_.views.size(); ++v)
            if (options_.views[v].photo)
                in_photo->render(frame, views_[v]);
        engine_.render(renderer, frame, model_views_, model_outputs_);
    }
    /// The width of view v's frames: the size, or the photo view's at the photo's aspect.
    int view_width(std::size_t v) const {
        if (!options_.views[v].photo)
            return options_.size;
        return (in_photo_ ? in_photo_ : animation_in_photo_)->width();
    }
    void frame_done() { progress_.update(double(++done_) / total_frames_); }

    const std::vector<Image>& views() const noexcept { return views_; }
    const FrameEngine& engine() const noexcept { return engine_; }
    std::string gl_renderer() const { return still_.gl_renderer(); }

private:
    const MorphOptions& options_;
    Timings& timings_;
    const CancelToken& cancel_;
    Progress& progress_;
    const bool animated_;
    FrameEngine engine_;
    render::Renderer still_;
    std::unique_ptr<render::Renderer> animation_;
    std::unique_ptr<InPhotoView> in_photo_, animation_in_photo_;
    Frame still_frame_, animation_frame_;
    std::vector<Image> views_;  // sized once: model_outputs_ points into it
    std::vector<render::View> model_views_;
    std::vector<Image*> model_outputs_;
    const int total_frames_;
    int done_ = 0;
};

/// Gives the pages of freed blocks back to the system. glibc returns a heap's memory only from
/// its top: the stills' thread shares an arena with the encoder's, whose GIF deltas and frames
/// grow above what the stills free, so in about one job in five 40-48 MB of freed sheet and
/// texture buffers stayed resident to the end (a peak of 401-411 MB instead of 361-377). Once,
/// when the stills are done: trimming after the sheet as well held the peak to 367 MB but cost
/// 2-3 % of the wall time in page faults on the pages given back (docs/BENCHMARKS.md).
void release_freed_memory() {
#if defined(__GLIBC__)
    malloc_trim(0);
#endif
}

/// The sheet's key frames: t and every view of each (a row per view). Their textures are not
/// kept: the stills that need them (the meshes' PNGs, the GLB's) make them again from the engine
/// one at a time, so that eleven 1024 x 1024 textures are not held beside the animation.
struct KeyFrames {
    std::vector<float> t;
    std::vector<std::vector<Image>> rows;
};

KeyFrames draw_key_frames(FrameDrawer& drawer, int count) {
    KeyFrames keys;
    for (int k = 0; k < count; ++k) {
        const float t = float(k) / float(count - 1);
        drawer.draw(t, false);
        keys.t.push_back(t);
        keys.rows.resize(drawer.views().size());
        for (std::size_t v = 0; v < keys.rows.size(); ++v)
            keys.rows[v].push_back(drawer.views()[v]);
        drawer.frame_done();
    }
    return keys;
}

/// The GLB's one texture: the texture morph half way, of the albedos where the job estimated the
/// light (a viewer lights the PBR material itself; the photos' light would be applied twice),
/// else of the photo textures. The engine morphs the albedos for every shading but photo.
Image glb_texture(const io::Scene& scene, const FrameEngine& engine, const MorphOptions& options) {
    Image texture;
    if (scene.has_albedo() && options.render.shading == render::Shading::photo) {
        texture = Image(scene.albedo_a.width, scene.albedo_a.height);
        morph::TextureMorph(scene.albedo_a, scene.albedo_b, scene.uv_landmarks_a,
                            scene.uv_landmarks_b, options.texture_morph,
                            io::part_patch_corners(scene.parts))
            .frame(0.5f, texture);
    } else {
        engine.texture(0.5f, texture, TextureDetail::full);
    }
    return texture;
}

/// The stills: the sheet, the GLB, the meshes, the overlays and the viewer's scene, in that
/// order, the key frames' pictures let go once the sheet is made (before it is encoded). Runs
/// beside the animation: `engine` is only read.
void write_stills(const fs::path& dir, const PairResult& pair, const MorphOptions& options,
                  const FrameEngine& engine, KeyFrames keys) {
    // The sheet first: the key frames' pictures are let go as soon as it is made, and its
    // encoding's buffers (the sheet and its filtered rows, 19 MB each at 11 x 2 frames of
    // 512 x 512) are held while the animation's own (the GIF's frames) are still small.
    if (options.sheet) {
        Image sheet = exporter::make_sheet(keys.rows, keys.t);
        keys.rows = {};  // before the sheet's encoding, whose buffers are as large
        exporter::write_png(dir / "sheet.png", sheet);
    }
    keys.rows = {};  // without a sheet
    // What the frames draw: the skin with the mouth cap or the mouth's part, and the eyes.
    const io::Scene& scene = pair.scene;
    Mesh mesh_a;
    mesh_a.vertices = scene.a;
    mesh_a.triangles = io::drawn_triangles(scene);
    mesh_a.uvs = scene.uvs;
    mesh_a.parts = io::drawn_parts(scene);
    if (options.glb) {
        exporter::GlbInput glb;
        glb.a = mesh_a;
        // The normals of the frames: of the skin and the parts, not of the cap.
        compute_vertex_normals(scene.a, scene.triangles, glb.a.normals);
        glb.b_vertices = scene.b;
        compute_vertex_normals(scene.b, scene.triangles, glb.b_normals);
        glb.texture = glb_texture(scene, engine, options);
        glb.duration_s = 2.0 * options.frames / options.fps;
        exporter::write_glb(dir / "morph.glb", glb);
    }
    if (options.meshes)
        exporter::write_mesh_sequence_from(dir, mesh_a, scene.b, keys.t,
                                           [&](std::size_t i, Image& out) {
                                               engine.texture(keys.t[i], out, TextureDetail::full);
                                           });
    for (int i = 0; options.overlays && i < 2; ++i) {
        const char* suffix = i == 0 ? "a" : "b";
        const PhotoResult& p = pair.photos[i];
        exporter::write_png(dir / fmt::format("landmarks_{}.png", suffix),
                            exporter::draw_landmarks(p.photo, {p.landmarks}));
        exporter::write_png(dir / fmt::format("fit_{}.png", suffix),
                            exporter::draw_fit_overlay(p.photo, p.fit, p.landmarks));
    }
    // What `facetween view OUT` needs to morph live (docs/VIEWER.md).
    if (options.scene)
        io::write_scene(dir / "viewer", pair.scene);
    release_freed_memory();
}

/// The animation into morph.mp4 / morph.gif, encoded on a thread of its own as the frames come.
void write_animation(const fs::path& dir, const MorphOptions& options, FrameDrawer& drawer,
                     Timings& timings) {
    int width = 0;
    for (std::size_t v = 0; v < options.views.size(); ++v)
        width += drawer.view_width(v);
    std::vector<std::unique_ptr<exporter::FrameWriter>> writers;
    if (options.video)
        writers.push_back(std::make_unique<exporter::Mp4Writer>(
            dir / "morph.mp4", width, options.size, options.fps, options.mp4));
    if (options.gif)
        writers.push_back(std::make_unique<exporter::GifWriter>(
            dir / "morph.gif", width, options.size, options.fps, true, options.gif_encoder));
    FrameEncoder encoder(std::move(writers));
    for (const float t : animate::frame_times(options.frames, options.easing, options.ping_pong)) {
        drawer.draw(t, true);
        Image frame = encoder.recycled_frame();
        place_side_by_side(drawer.views(), frame);
        encoder.push(std::move(frame));
        drawer.frame_done();
    }
    const auto last_frame = Clock::now();
    timings.encode += encoder.finish();
    timings.wait_encoder += encoder.waited_ms();
    timings.encoder_tail += ms_since(last_frame);
}

}  // namespace

io::OutputFolderOptions output_folder_options(const Resources& resources,
                                              const std::array<fs::path, 2>& photos,
                                              const MorphOptions& options) {
    io::OutputFolderOptions folder;
    folder.overwrite = options.force;
    folder.keep = {photos[0], photos[1], resources.face_model().dir};
    return folder;
}

MorphResult write_outputs(const PairResult& pair, const MorphOptions& options,
                          io::StagedDirectory& folder, const model::FaceModel& model,
                          const CancelToken& cancel, Progress& progress) {
    options.validate();
    const auto start = Clock::now();
    MorphResult result;
    result.timings = pair.timings;
    Timings& timings = result.timings;
    const fs::path dir = folder.path();

    progress.begin_stage("render");
    FrameDrawer drawer(pair, options, timings, cancel, progress);
    // The key frames feed the sheet, the GLB's texture and the meshes' textures.
    KeyFrames keys = draw_key_frames(drawer, options.needs_key_frames() ? options.sheet_frames : 0);

    // The stills need nothing more than the key frames: they are written on a thread of their
    // own while the animation renders.
    double stills_ms = 0;
    auto stills = std::async(std::launch::async, [&] {
        StageTimer timer(stills_ms);
        write_stills(dir, pair, options, drawer.engine(), std::move(keys));
    });
    // Whatever happens below, the stills' thread is done with the locals before they go.
    struct JoinStills {
        std::future<void>& future;
        ~JoinStills() {
            if (future.valid())
                future.wait();
        }
    } join_stills{stills};
    if (options.video || options.gif)
        write_animation(dir, options, drawer, timings);
    progress.end_stage();
    progress.begin_stage("encode");
    {
        StageTimer timer(timings.stills_tail);
        stills.get();
    }
    timings.encode += stills_ms;
    progress.end_stage();
    cancel.check();

    // report.json cannot hold the time it takes to write: `report` (it and the list of the
    // files) is in the returned timings only.
    const auto report_start = Clock::now();
    timings.total += ms_since(start);
    io::write_text_atomic(dir / "report.json",
                          make_report(pair, options, model, timings, drawer.gl_renderer()));
    for (const auto& entry : fs::recursive_directory_iterator(dir)) {
        if (entry.is_regular_file())
            result.files.push_back(fs::relative(entry.path(), dir).string());
    }
    result.timings.report = ms_since(report_start);
    std::sort(result.files.begin(), result.files.end());
    result.warnings = pair.warnings;
    for (int i = 0; i < 2; ++i) {
        result.nme[i] = pair.photos[i].fit.nme;
        result.nme_model[i] = pair.photos[i].fit.nme_model;
    }
    result.coverage = pair.texture.coverage();
    return result;
}

MorphResult write_outputs(const PairResult& pair, const MorphOptions& options, const fs::path& out,
                          const model::FaceModel& model, const std::vector<fs::path>& keep,
                          const CancelToken& cancel, Progress& progress) {
    io::StagedDirectory staged(out, {options.force, keep});
    MorphResult result = write_outputs(pair, options, staged, model, cancel, progress);
    cancel.check();
    staged.commit();
    result.out = staged.target();
    return result;
}

}  // namespace facetween::pipeline
