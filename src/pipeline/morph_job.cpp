#include "facetween/pipeline/morph_job.hpp"

#include <algorithm>
#include <bit>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/error.hpp"
#include "facetween/core/version.hpp"
#include "facetween/export/gif.hpp"
#include "facetween/export/gltf.hpp"
#include "facetween/export/mesh_sequence.hpp"
#include "facetween/export/mp4.hpp"
#include "facetween/export/overlay.hpp"
#include "facetween/export/png.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/model/mouth.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "facetween/pipeline/scene.hpp"
#include "facetween/render/renderer.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/fuse.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

double ms_since(Clock::time_point start) {
    return std::chrono::duration<double, std::milli>(Clock::now() - start).count();
}

/// Adds the time of a scope to a stage's total.
class StageTimer {
public:
    explicit StageTimer(double& total) : total_(total), start_(Clock::now()) {}
    ~StageTimer() { total_ += ms_since(start_); }

private:
    double& total_;
    Clock::time_point start_;
};

/// NME above which a shared-identity fit suggests two different people.
constexpr double different_people_nme = 0.045;

/// Both photos through one stage, the second on another thread (the stages are independent per
/// photo). Exceptions come out of the call as they would sequentially, A's first.
template <typename F>
auto for_both(F&& f) {
    auto second = std::async(std::launch::async, [&] { return f(1); });
    auto first = f(0);
    auto b = second.get();
    return std::array{std::move(first), std::move(b)};
}

/// Frames of all views next to each other.
void place_side_by_side(const std::vector<Image>& views, Image& out) {
    const int w = views[0].width, h = views[0].height, c = views[0].channels;
    if (out.width != w * int(views.size()) || out.height != h || out.channels != c) {
        out = Image(w * int(views.size()), h, c);
    }
    for (std::size_t v = 0; v < views.size(); ++v) {
        for (int y = 0; y < h; ++y) {
            std::copy_n(views[v].at(0, y), views[v].row_stride(), out.at(int(v) * w, y));
        }
    }
}

/// The texture size of the animation's frames: the smallest power of two at least as large as a
/// rendered view (the face covers part of it, so this keeps about a texel per pixel), never more
/// than the texture size asked for.
int animation_texture_size(const MorphOptions& options) {
    const auto size = static_cast<unsigned>(std::max(options.size, 256));
    return std::min(options.texture_size, static_cast<int>(std::bit_ceil(size)));
}

/// `image` resampled to size x size (area averaging).
Image downscaled(const Image& image, int size) {
    Image out(size, size, image.channels);
    cv::Mat target = io::mat_view(out);
    cv::resize(io::mat_view(image), target, target.size(), 0, 0, cv::INTER_AREA);
    return out;
}

/// The animation's frames encoded (MP4 and / or GIF) on a thread of their own while the next
/// ones render, with at most `capacity` frames waiting between the two. An encoder error stops
/// the producer at its next push() and comes out of push() or finish(); destroying the encoder
/// without finish() stops the thread and leaves the writers unfinished (no file is left).
class FrameEncoder {
public:
    explicit FrameEncoder(std::vector<std::unique_ptr<exporter::FrameWriter>> writers,
                          std::size_t capacity = 4)
        : writers_(std::move(writers)), capacity_(capacity) {
        thread_ = std::thread([this] { run(); });
    }
    ~FrameEncoder() { stop(); }
    FrameEncoder(const FrameEncoder&) = delete;
    FrameEncoder& operator=(const FrameEncoder&) = delete;

    /// A frame buffer the encoder is done with (or an empty image), to fill and push().
    Image recycled_frame() {
        const std::lock_guard lock(mutex_);
        if (spare_.empty())
            return {};
        Image frame = std::move(spare_.back());
        spare_.pop_back();
        return frame;
    }

    void push(Image frame) {
        std::unique_lock lock(mutex_);
        changed_.wait(lock, [&] { return queue_.size() < capacity_ || error_; });
        if (error_)
            std::rethrow_exception(error_);
        queue_.push_back(std::move(frame));
        changed_.notify_all();
    }

    /// Encodes what is queued, finishes the files; returns the milliseconds the encoder thread
    /// spent working.
    double finish() {
        {
            const std::lock_guard lock(mutex_);
            closing_ = true;
        }
        changed_.notify_all();
        thread_.join();
        if (error_)
            std::rethrow_exception(error_);
        return busy_ms_;
    }

private:
    void run() {
        try {
            for (;;) {
                Image frame;
                {
                    std::unique_lock lock(mutex_);
                    changed_.wait(lock, [&] { return !queue_.empty() || closing_ || stopping_; });
                    if (stopping_)
                        return;
                    if (queue_.empty())
                        break;
                    frame = std::move(queue_.front());
                    queue_.pop_front();
                }
                changed_.notify_all();
                StageTimer timer(busy_ms_);
                for (const auto& writer : writers_)
                    writer->add(frame);
                const std::lock_guard lock(mutex_);
                spare_.push_back(std::move(frame));
            }
            StageTimer timer(busy_ms_);
            for (const auto& writer : writers_)
                writer->finish();
        } catch (...) {
            const std::lock_guard lock(mutex_);
            error_ = std::current_exception();
            changed_.notify_all();
        }
    }

    void stop() noexcept {
        if (!thread_.joinable())
            return;
        {
            const std::lock_guard lock(mutex_);
            stopping_ = true;
        }
        changed_.notify_all();
        thread_.join();
    }

    std::vector<std::unique_ptr<exporter::FrameWriter>> writers_;
    const std::size_t capacity_;
    std::mutex mutex_;
    std::condition_variable changed_;
    std::deque<Image> queue_;
    std::vector<Image> spare_;
    bool closing_ = false, stopping_ = false;
    std::exception_ptr error_;
    double busy_ms_ = 0;
    std::thread thread_;
};

nlohmann::json pose_json(const fit::Pose& pose) {
    return {{"yaw", pose.yaw_deg}, {"pitch", pose.pitch_deg}, {"roll", pose.roll_deg}};
}

/// fit::projected_landmarks as JSON: [x, y] or null per landmark.
nlohmann::json projected_landmarks_json(const fit::PhotoFit& fit) {
    nlohmann::json points = nlohmann::json::array();
    for (const auto& p : fit::projected_landmarks(fit))
        points.push_back(p ? nlohmann::json{p->x(), p->y()} : nlohmann::json(nullptr));
    return points;
}

std::vector<float> to_vector(const Eigen::VectorXf& v) {
    return {v.data(), v.data() + v.size()};
}

}  // namespace

IdentityMode parse_identity_mode(const std::string& name) {
    if (name == "shared")
        return IdentityMode::shared;
    if (name == "separate")
        return IdentityMode::separate;
    fail(ErrorKind::usage, "--identity {}: expected 'shared' or 'separate'", name);
}

void MorphOptions::validate() const {
    if (frames < 2 || frames > 10000)
        fail(ErrorKind::usage, "--frames {}: expected 2..10000", frames);
    if (fps < 1 || fps > 120)
        fail(ErrorKind::usage, "--fps {}: expected 1..120", fps);
    if (size < 64 || size > 4096)
        fail(ErrorKind::usage, "--size {}: expected 64..4096", size);
    if (texture_size < 256 || texture_size > 4096)
        fail(ErrorKind::usage, "--texture-size {}: expected 256..4096", texture_size);
    if (views.empty())
        fail(ErrorKind::usage, "--views: at least one view is needed");
    if (animation_samples < 1 || animation_samples > 16)
        fail(ErrorKind::usage, "animation samples {}: expected 1..16", animation_samples);
    if (sheet_frames < 2 || sheet_frames > 21)
        fail(ErrorKind::usage, "sheet frames {}: expected 2..21", sheet_frames);
    fit.validate();
    render::RenderOptions r = render;
    r.width = r.height = size;
    r.validate();
}

// --- Resources ------------------------------------------------------------------------------

struct Resources::Impl {
    std::optional<landmarks::LandmarkDetector> detector;
    MatrixX3i render_triangles, mouth_cap;
    model::FaceModel face;
    std::unique_ptr<fit::Fitter> fitter;
    std::mutex mutex;
    std::map<int, texture::UvRaster> rasters;
    std::vector<int> symmetry;
};

Resources::Resources(const fs::path& model_dir, const fit::FitOptions& fit_options)
    : impl_(std::make_unique<Impl>()) {
    // The predictor (about a second) loads on another thread while the model is read and the
    // fitter makes its precomputation here. A missing predictor is reported first, as it would be
    // if they loaded one after the other.
    auto detector = std::async(std::launch::async, [] { return landmarks::LandmarkDetector(); });
    try {
        impl_->face = model::load_face_model(model::find_model_dir(model_dir));
        impl_->fitter = std::make_unique<fit::Fitter>(impl_->face, fit_options);
    } catch (...) {
        detector.get();
        throw;
    }
    impl_->detector.emplace(detector.get());
    const model::MorphableModel& m = impl_->face.model;
    impl_->mouth_cap = model::mouth_cap(impl_->face);
    const MatrixX3i& cap = impl_->mouth_cap;
    impl_->render_triangles.resize(m.triangles.rows() + cap.rows(), 3);
    impl_->render_triangles << m.triangles, cap;
}

Resources::~Resources() = default;

const landmarks::LandmarkDetector& Resources::detector() const {
    return *impl_->detector;
}
const model::FaceModel& Resources::face_model() const {
    return impl_->face;
}
const fit::Fitter& Resources::fitter() const {
    return *impl_->fitter;
}
const MatrixX3i& Resources::render_triangles() const {
    return impl_->render_triangles;
}
const MatrixX3i& Resources::mouth_cap() const {
    return impl_->mouth_cap;
}

const texture::UvRaster& Resources::uv_raster(int size) {
    std::lock_guard lock(impl_->mutex);
    auto it = impl_->rasters.find(size);
    if (it == impl_->rasters.end()) {
        const model::MorphableModel& m = impl_->face.model;
        Mesh mesh;
        mesh.vertices = Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
        mesh.triangles = m.triangles;
        mesh.uvs = m.uvs;
        it = impl_->rasters.emplace(size, texture::build_uv_raster(mesh, size)).first;
    }
    return it->second;
}

const std::vector<int>& Resources::symmetry() {
    std::lock_guard lock(impl_->mutex);
    if (impl_->symmetry.empty()) {
        const model::MorphableModel& m = impl_->face.model;
        impl_->symmetry =
            texture::build_symmetry_map(m.instance(Eigen::VectorXf::Zero(m.identity_count()),
                                                   Eigen::VectorXf::Zero(m.expression_count())));
    }
    return impl_->symmetry;
}

// --- The job --------------------------------------------------------------------------------

namespace {

/// Where the job may write OUT: --force as overwrite; the photos and the model folder kept.
io::OutputFolderOptions output_folder_options(const Resources& resources, const fs::path& a,
                                              const fs::path& b, const MorphOptions& options) {
    io::OutputFolderOptions folder;
    folder.overwrite = options.force;
    folder.keep = {a, b, resources.face_model().dir};
    return folder;
}

}  // namespace

MorphResult run_morph(Resources& resources, const fs::path& a, const fs::path& b,
                      const fs::path& out, const MorphOptions& options, Progress& progress) {
    options.validate();
    const auto start = Clock::now();
    MorphResult result;
    Timings& timings = result.timings;
    const std::array<fs::path, 2> paths{a, b};

    // Refuse an existing or unwritable OUT before any work.
    io::StagedDirectory staged(out, output_folder_options(resources, a, b, options));
    const fs::path dir = staged.path();

    // 1. Load and detect, the two photos in parallel.
    progress.begin_stage("load");
    std::array<Image, 2> photos;
    {
        StageTimer timer(timings.load);
        auto loaded = for_both([&](int i) { return io::load_image_with_warnings(paths[i]); });
        for (int i = 0; i < 2; ++i) {
            photos[i] = std::move(loaded[i].image);
            for (std::string& warning : loaded[i].warnings)
                result.warnings.push_back(std::move(warning));
        }
    }
    progress.end_stage();
    progress.begin_stage("detect");
    std::array<std::vector<std::pair<Rect, double>>, 2> boxes;
    {
        StageTimer timer(timings.detect);
        boxes = for_both([&](int i) { return resources.detector().detect_boxes(photos[i]); });
    }
    for (int i = 0; i < 2; ++i) {
        landmarks::require_face(boxes[i].size(), paths[i].string());
        if (boxes[i].size() > 1)
            result.warnings.push_back(fmt::format("{} faces found in {}; the largest is used",
                                                  boxes[i].size(), paths[i].string()));
    }
    std::array<FaceLandmarks, 2> marks;
    {
        StageTimer timer(timings.landmarks);
        marks = for_both([&](int i) {
            return resources.detector().place_landmarks(photos[i], boxes[i][0].first);
        });
    }
    progress.end_stage();

    // 2. Fit: one identity for both photos (or one each, as in the paper).
    progress.begin_stage("fit");
    std::array<fit::PhotoFit, 2> fits;
    std::array<Eigen::VectorXf, 2> identities;
    {
        StageTimer timer(timings.fit);
        std::array<fit::PhotoInput, 2> inputs;
        for (int i = 0; i < 2; ++i)
            inputs[i] = {marks[i], photos[i].width, photos[i].height};
        if (options.identity == IdentityMode::shared) {
            fit::JointFit joint = resources.fitter().fit({inputs[0], inputs[1]}, options.fit);
            identities = {joint.identity, joint.identity};
            fits = {std::move(joint.photos[0]), std::move(joint.photos[1])};
        } else {
            auto single =
                for_both([&](int i) { return resources.fitter().fit({inputs[i]}, options.fit); });
            for (int i = 0; i < 2; ++i) {
                identities[i] = single[i].identity;
                fits[i] = std::move(single[i].photos[0]);
            }
        }
    }
    for (int i = 0; i < 2; ++i)
        result.nme[i] = fits[i].nme, result.nme_model[i] = fits[i].nme_model;
    if (options.identity == IdentityMode::shared) {
        const double worst = std::max(fits[0].nme_model, fits[1].nme_model);
        if (worst > different_people_nme) {
            result.warnings.push_back(
                fmt::format("the shared-identity fit is poor (NME {:.3f} before refinement): the "
                            "photos may show two "
                            "different people; --identity separate fits each on its own",
                            worst));
        }
    }
    progress.end_stage();

    // 3. Textures: extraction through the depth buffer, fusion and hole filling, UV landmarks.
    progress.begin_stage("texture");
    texture::FusedTextures fused;
    std::array<std::vector<Eigen::Vector2f>, 2> uv_marks;
    {
        StageTimer timer(timings.texture);
        const texture::UvRaster& raster = resources.uv_raster(options.texture_size);
        const std::vector<int>& symmetry = resources.symmetry();
        texture::ExtractOptions extract_options;
        extract_options.size = options.texture_size;
        auto extracted = for_both([&](int i) {
            return texture::extract_texture(photos[i], fits[i].mesh, fits[i].camera, raster,
                                            extract_options);
        });
        fused = texture::fuse_textures(extracted[0], extracted[1], raster, symmetry, fits[0].mesh);
        for (int i = 0; i < 2; ++i)
            uv_marks[i] = texture::landmarks_in_uv(marks[i], fits[i].mesh, fits[i].camera);
    }
    result.coverage = 0.5 * (fused.coverage_a + fused.coverage_b);
    progress.end_stage();

    // 4. Morph and render: the sheet's key frames, then the animation.
    const morph::TextureMorph texture_morph(fused.a, fused.b, uv_marks[0], uv_marks[1]);
    // The animation's frames pass by at `size` pixels: a texture much larger than the rendered
    // face only costs morph and upload time, so they get one of about the rendered size.
    const int animation_texture = animation_texture_size(options);
    std::optional<morph::TextureMorph> animation_morph;
    Image animation_texture_buffer;  // its frames, when animation_morph is used
    if (animation_texture < options.texture_size && (options.video || options.gif)) {
        animation_morph.emplace(downscaled(fused.a, animation_texture),
                                downscaled(fused.b, animation_texture), uv_marks[0], uv_marks[1]);
        animation_texture_buffer = Image(animation_texture, animation_texture, 3);
    }
    const Mesh& mesh_a = fits[0].mesh;
    const animate::MeshMorph mesh_morph(mesh_a.vertices, fits[1].mesh.vertices, mesh_a.triangles);
    render::RenderOptions render_options = options.render;
    render_options.width = render_options.height = options.size;
    // The sheet's stills get the multisampled renderer; the animation frames, which pass by and
    // are encoded lossily anyway, a single-sample one (multisampling quadruples a frame's cost on
    // llvmpipe, see docs/BENCHMARKS.md).
    render::Renderer renderer(render_options);
    renderer.set_topology(resources.render_triangles(), mesh_a.uvs);
    std::unique_ptr<render::Renderer> animation_renderer;
    // They also do without mipmaps when their texture is no larger than a view (about a texel
    // per pixel): trilinear filtering costs a third of a frame on llvmpipe.
    render::RenderOptions animation_options = render_options;
    animation_options.samples = options.animation_samples;
    animation_options.mipmaps = render_options.mipmaps && animation_texture > options.size;
    if ((animation_options.samples != render_options.samples ||
         animation_options.mipmaps != render_options.mipmaps) &&
        (options.video || options.gif)) {
        animation_renderer = std::make_unique<render::Renderer>(animation_options);
        animation_renderer->set_topology(resources.render_triangles(), mesh_a.uvs);
    }
    const render::Framing framing =
        render::frame_meshes({&mesh_a.vertices, &fits[1].mesh.vertices});

    MatrixX3f vertices(mesh_a.vertex_count(), 3), normals(mesh_a.vertex_count(), 3);
    Image morphed(options.texture_size, options.texture_size, 3);
    std::vector<Image> views(options.views.size());
    // One frame at t: mesh, texture, every view.
    const auto draw = [&](float t, const morph::TextureMorph& tm, Image& texture,
                          render::Renderer& target) {
        {
            StageTimer timer(timings.morph);
            tm.frame(t, texture);
        }
        StageTimer timer(timings.render);
        mesh_morph.evaluate(t, vertices, normals);
        target.set_texture(texture);
        for (std::size_t v = 0; v < options.views.size(); ++v) {
            target.render(vertices, normals, options.views[v], framing, views[v]);
        }
    };

    progress.begin_stage("render");
    const int total_frames = options.sheet_frames + options.frames;
    int done = 0;
    std::vector<float> key_t(static_cast<std::size_t>(options.sheet_frames));
    std::vector<Image> key_textures, sheet_rows[2];
    for (int k = 0; k < options.sheet_frames; ++k) {
        key_t[k] = float(k) / float(options.sheet_frames - 1);
        draw(key_t[k], texture_morph, morphed, renderer);
        key_textures.push_back(morphed);
        sheet_rows[0].push_back(views[0]);
        if (views.size() > 1)
            sheet_rows[1].push_back(views[1]);
        progress.update(double(++done) / total_frames);
    }

    // 5. Everything else into OUT. The stills (sheet, overlays, GLB, meshes, the viewer's scene)
    // need nothing more than the key frames: they are written on a thread of their own while the
    // animation renders, and the animation's frames are encoded on another as they come.
    double stills_ms = 0;
    auto stills = std::async(std::launch::async, [&] {
        StageTimer timer(stills_ms);
        exporter::write_png(dir / "sheet.png",
                            exporter::make_sheet(sheet_rows[0], sheet_rows[1], key_t));
        for (int i = 0; i < 2; ++i) {
            const char* suffix = i == 0 ? "a" : "b";
            exporter::write_png(dir / fmt::format("landmarks_{}.png", suffix),
                                exporter::draw_landmarks(photos[i], {marks[i]}));
            exporter::write_png(dir / fmt::format("fit_{}.png", suffix),
                                exporter::draw_fit_overlay(photos[i], fits[i], marks[i]));
        }
        if (options.glb) {
            exporter::GlbInput glb;
            glb.a = mesh_a;
            glb.b_vertices = fits[1].mesh.vertices;
            glb.b_normals = fits[1].mesh.normals;
            // One texture serves the whole glTF animation: the texture morph half way.
            glb.texture = key_textures[key_textures.size() / 2];
            glb.duration_s = 2.0 * options.frames / options.fps;
            exporter::write_glb(dir / "morph.glb", glb);
        }
        if (options.meshes)
            exporter::write_mesh_sequence(dir, mesh_a, fits[1].mesh.vertices, key_t, key_textures);
        // What `facetween view OUT` needs to morph live (docs/VIEWER.md).
        write_scene(dir / "viewer", {mesh_a.vertices, fits[1].mesh.vertices, mesh_a.triangles,
                                     resources.mouth_cap(), mesh_a.uvs, fused.a, fused.b,
                                     uv_marks[0], uv_marks[1], framing});
    });
    // Whatever happens below, the stills' thread is done with the locals before they go.
    struct JoinStills {
        std::future<void>& future;
        ~JoinStills() {
            if (future.valid())
                future.wait();
        }
    } join_stills{stills};

    if (options.video || options.gif) {
        const int width = options.size * int(options.views.size());
        std::vector<std::unique_ptr<exporter::FrameWriter>> writers;
        if (options.video)
            writers.push_back(std::make_unique<exporter::Mp4Writer>(dir / "morph.mp4", width,
                                                                    options.size, options.fps));
        if (options.gif)
            writers.push_back(std::make_unique<exporter::GifWriter>(dir / "morph.gif", width,
                                                                    options.size, options.fps));
        FrameEncoder encoder(std::move(writers));
        const morph::TextureMorph& tm = animation_morph ? *animation_morph : texture_morph;
        Image& texture = animation_morph ? animation_texture_buffer : morphed;
        for (const float t :
             animate::frame_times(options.frames, options.easing, options.ping_pong)) {
            draw(t, tm, texture, animation_renderer ? *animation_renderer : renderer);
            Image frame = encoder.recycled_frame();
            place_side_by_side(views, frame);
            encoder.push(std::move(frame));
            progress.update(double(++done) / total_frames);
        }
        timings.encode += encoder.finish();
    }
    progress.end_stage();
    progress.begin_stage("encode");
    stills.get();
    timings.encode += stills_ms;
    progress.end_stage();

    timings.total = ms_since(start);
    nlohmann::json report;
    report["version"] = fmt::format("{} (git {})", version_string, git_revision);
    report["identity_mode"] = options.identity == IdentityMode::shared ? "shared" : "separate";
    for (int i = 0; i < 2; ++i) {
        nlohmann::json in;
        in["path"] = paths[i].string();
        in["width"] = photos[i].width;
        in["height"] = photos[i].height;
        in["faces_found"] = boxes[i].size();
        in["face_box"] = {boxes[i][0].first.left, boxes[i][0].first.top, boxes[i][0].first.width,
                          boxes[i][0].first.height};
        in["landmarks"] = nlohmann::json::array();
        for (const auto& p : marks[i].points)
            in["landmarks"].push_back({p.x(), p.y()});
        in["pose"] = pose_json(fits[i].pose);
        in["scale_px_per_unit"] = fits[i].camera.scale;
        in["expression"] = to_vector(fits[i].expression);
        in["fit"] = {{"landmark_error_px", fits[i].landmark_error_px},
                     {"nme", fits[i].nme},
                     {"nme_model", fits[i].nme_model},
                     {"points", fits[i].correspondences.vertex.size()},
                     {"projected_landmarks", projected_landmarks_json(fits[i])}};
        if (options.identity == IdentityMode::separate)
            in["identity"] = to_vector(identities[i]);
        report["inputs"].push_back(in);
    }
    report["identity"] = to_vector(identities[0]);
    const model::MorphableModel& m = resources.face_model().model;
    report["model"] = {{"vertices", m.vertex_count()},
                       {"triangles", m.triangles.rows()},
                       {"identity_components", m.identity_count()},
                       {"expressions", m.blendshape_names},
                       {"dir", resources.face_model().dir.string()}};
    const fit::FitOptions& fit_options = options.fit;  // what the job fitted with
    report["fit"] = {{"identity_prior_weight", fit_options.identity_prior_weight},
                     {"refine", fit_options.refine}};
    report["texture"] = {{"size", options.texture_size},     {"coverage", result.coverage},
                         {"coverage_a", fused.coverage_a},   {"coverage_b", fused.coverage_b},
                         {"inpainted_a", fused.inpainted_a}, {"inpainted_b", fused.inpainted_b}};
    report["animation"] = {{"frames", options.frames},
                           {"fps", options.fps},
                           {"size", options.size},
                           {"easing", animate::easing_name(options.easing)},
                           {"ping_pong", options.ping_pong},
                           {"views", options.views.size()},
                           {"renderer", renderer.gl_renderer()}};
    report["warnings"] = result.warnings;
    report["timings_ms"] = {
        {"load", timings.load},     {"detect", timings.detect},   {"landmarks", timings.landmarks},
        {"fit", timings.fit},       {"texture", timings.texture}, {"morph", timings.morph},
        {"render", timings.render}, {"encode", timings.encode},   {"total", timings.total}};
    io::write_text_atomic(dir / "report.json", report.dump(2) + "\n");

    for (const auto& entry : fs::recursive_directory_iterator(dir)) {
        if (entry.is_regular_file())
            result.files.push_back(fs::relative(entry.path(), dir).string());
    }
    std::sort(result.files.begin(), result.files.end());
    staged.commit();
    result.out = staged.target();
    return result;
}

}  // namespace facetween::pipeline
