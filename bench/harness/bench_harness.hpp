#pragma once
// Measuring what a frame and each stage of the job cost, shared by `facetween bench` and the
// Google Benchmark programs in bench/ (not installed: a tool of this tree, not library API) [paper:
// Table 1, milliseconds per interpolated mesh at the Surrey model's resolutions; here also against
// the memcpy bound, and the whole frame].

#include <array>
#include <chrono>
#include <cstddef>
#include <ctime>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/render/renderer.hpp"

namespace facetween::bench {

/// The Surrey Face Model's resolutions, the rows of the paper's Table 1.
inline constexpr std::array<Eigen::Index, 3> table1_vertex_counts{3448, 16759, 29587};

/// CPU seconds used so far by the whole process (all threads, llvmpipe's and OpenCV's included).
double process_cpu_seconds();
/// CPU seconds used so far by the calling thread (the figure for single-threaded work: other
/// threads of the process, e.g. a thread pool still spinning, do not count).
double thread_cpu_seconds();

/// Median, smallest and largest of a set of samples (all 0 for none).
struct Spread {
    double median = 0, min = 0, max = 0;
    int count = 0;
};
Spread spread_of(std::vector<double> samples);

/// Cost per call in milliseconds: wall clock and process CPU, one sample per repetition.
struct Timing {
    Spread wall_ms, cpu_ms;
};

/// One repetition: calls `fn` until at least `min_seconds` of wall time have passed (at least
/// once) and returns {wall ms, process CPU ms, calling thread's CPU ms} per call.
template <typename F>
std::array<double, 3> time_batch(F&& fn, double min_seconds) {
    using Clock = std::chrono::steady_clock;
    const auto start = Clock::now();
    const double cpu_start = process_cpu_seconds(), thread_start = thread_cpu_seconds();
    long calls = 0;
    double elapsed = 0;
    do {
        fn();
        ++calls;
        elapsed = std::chrono::duration<double>(Clock::now() - start).count();
    } while (elapsed < min_seconds);
    const double n = double(calls);
    return {1e3 * elapsed / n, 1e3 * (process_cpu_seconds() - cpu_start) / n,
            1e3 * (thread_cpu_seconds() - thread_start) / n};
}

/// `repetitions` batches of time_batch after one warm-up call.
template <typename F>
Timing time_calls(F&& fn, int repetitions, double min_seconds) {
    fn();
    std::vector<double> wall, cpu;
    for (int r = 0; r < repetitions; ++r) {
        const auto [w, c, unused] = time_batch(fn, min_seconds);
        wall.push_back(w);
        cpu.push_back(c);
    }
    return {spread_of(wall), spread_of(cpu)};
}

/// The least memory traffic of one interpolated frame of `vertices` vertices, in bytes: both end
/// meshes read and the in-between written (3 x 12 bytes per vertex). With normals also the
/// triangles (#F x 3 int) read and the normals written.
std::size_t interpolation_bytes(Eigen::Index vertices);
std::size_t interpolation_with_normals_bytes(Eigen::Index vertices, Eigen::Index triangles);

/// The physical limit of an interpolation frame: a memcpy with the same traffic, i.e. copying
/// half of `traffic_bytes` (a copy reads and writes each byte once). Owns its buffers.
class MemcpyBound {
public:
    explicit MemcpyBound(std::size_t traffic_bytes);
    /// One copy.
    void run();
    std::size_t copied_bytes() const noexcept { return from_.size(); }

private:
    std::vector<unsigned char> from_, to_;
};

/// A face model at one of the Table 1 resolutions and where it came from.
struct ModelAtResolution {
    model::MorphableModel model;
    bool from_file = false;  ///< true: the model folder's own sfm_shape_<N>.bin
    std::string source;      ///< that file, or "subdivided from <N> vertices"
};

/// The model at exactly `vertex_count` vertices: sfm_shape_<N>.bin of `base.dir` (with
/// expression_blendshapes_<N>.bin when present) where that file exists, `base` itself when it
/// has that size, else model::subdivide of `base`. Error(model) when the file is corrupt or has
/// another vertex count; Error(usage) when vertex_count is below base's.
ModelAtResolution model_at_resolution(const model::FaceModel& base, Eigen::Index vertex_count);

/// The scene of `pair` on `model` (any resolution of the fitted model): the pair's own scene
/// (eyes and mouth included) when `model` has the fit's vertex count; else the end meshes are
/// model instances of the fitted identity with the expressions of photo A and B (entries past
/// the model's components are dropped), the textures and uv landmarks are the pair's, with no
/// mouth cap and no parts.
io::Scene scene_at_resolution(const pipeline::PairResult& pair, const model::MorphableModel& model);

/// How the Table 1 frame is rendered: the job's view size and animation samples, with mipmaps as
/// for its full-size texture (the frame's texture morph runs at texture_size).
render::RenderOptions frame_render_options(const pipeline::MorphOptions& job);

/// One frame of the animation through the job's pipeline::FrameEngine, split into its parts so
/// each can be timed: the mesh interpolation (vertices, then normals), the texture morph and the
/// render of one view. Preallocates every buffer; the renderer (EGL, llvmpipe on a CPU-only
/// machine) is made on first use, so the mesh parts run without one.
class FrameWorkload {
public:
    /// `render_options`: frame_render_options() of the job. Error(usage) for a bad scene (see
    /// pipeline::FrameEngine).
    FrameWorkload(io::Scene scene, const render::RenderOptions& render_options);
    ~FrameWorkload();

    /// vertices = (1 - t) a + t b.
    void interpolate(float t);
    /// Vertices and their normals.
    void interpolate_with_normals(float t);
    /// The texture morph's frame at t.
    void morph_texture(float t);
    /// Uploads the current morphed texture and renders the current mesh, front view, read back.
    void render();
    /// All of the above at t: one whole frame.
    void frame(float t);

    Eigen::Index vertex_count() const noexcept { return engine_.vertex_count(); }
    Eigen::Index triangle_count() const noexcept { return engine_.scene().triangles.rows(); }
    const Image& rendered() const noexcept { return rendered_; }
    const Image& morphed_texture() const noexcept { return frame_.texture; }
    /// GL_RENDERER of the renderer (made if needed).
    std::string gl_renderer();

private:
    render::Renderer& renderer();

    pipeline::FrameEngine engine_;
    render::RenderOptions render_options_;
    pipeline::Frame frame_;
    Image rendered_;
    std::unique_ptr<render::Renderer> renderer_;
};

}  // namespace facetween::bench
