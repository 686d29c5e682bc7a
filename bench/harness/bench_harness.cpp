#include "bench_harness.hpp"

#include <algorithm>
#include <cstring>
#include <filesystem>

#include "facetween/core/error.hpp"
#include "facetween/model/subdivide.hpp"
#include "facetween/render/framing.hpp"

namespace facetween::bench {
namespace fs = std::filesystem;

double process_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

double thread_cpu_seconds() {
    timespec ts{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

Spread spread_of(std::vector<double> samples) {
    Spread s;
    if (samples.empty())
        return s;
    std::sort(samples.begin(), samples.end());
    const std::size_t n = samples.size();
    s.median = n % 2 ? samples[n / 2] : 0.5 * (samples[n / 2 - 1] + samples[n / 2]);
    s.min = samples.front();
    s.max = samples.back();
    s.count = int(n);
    return s;
}

std::size_t interpolation_bytes(Eigen::Index vertices) {
    return 3 * std::size_t(vertices) * 3 * sizeof(float);
}

std::size_t interpolation_with_normals_bytes(Eigen::Index vertices, Eigen::Index triangles) {
    return 4 * std::size_t(vertices) * 3 * sizeof(float) + std::size_t(triangles) * 3 * sizeof(int);
}

MemcpyBound::MemcpyBound(std::size_t traffic_bytes)
    : from_(std::max<std::size_t>(traffic_bytes / 2, 1), 1), to_(from_.size(), 0) {}

void MemcpyBound::run() {
    std::memcpy(to_.data(), from_.data(), from_.size());
    // Keep the copy: the compiler must assume the destination is read.
    asm volatile("" : : "r"(to_.data()) : "memory");
}

ModelAtResolution model_at_resolution(const model::FaceModel& base, Eigen::Index vertex_count) {
    ModelAtResolution out;
    const std::string number = std::to_string(vertex_count);
    const fs::path file = base.dir / ("sfm_shape_" + number + ".bin");
    std::error_code ec;
    if (!base.dir.empty() && fs::exists(file, ec)) {
        out.model = model::load_morphable_model(file);
        if (out.model.vertex_count() != vertex_count)
            fail(ErrorKind::model, "{}: {} vertices, expected {} from its name", file.string(),
                 out.model.vertex_count(), vertex_count);
        const fs::path shapes = base.dir / ("expression_blendshapes_" + number + ".bin");
        if (fs::exists(shapes, ec)) {
            model::Blendshapes b = model::load_blendshapes(shapes);
            if (b.deformations.cols() > 0 && b.deformations.rows() != out.model.mean.size())
                fail(ErrorKind::model, "{}: blendshapes of {} coordinates for {} vertices",
                     shapes.string(), b.deformations.rows(), vertex_count);
            out.model.blendshapes = std::move(b.deformations);
            out.model.blendshape_names = std::move(b.names);
        }
        if (out.model.blendshapes.rows() != out.model.mean.size())
            out.model.blendshapes.resize(out.model.mean.size(), 0);
        out.from_file = true;
        out.source = file.string();
    } else if (base.model.vertex_count() == vertex_count) {
        out.model = base.model;
        out.from_file = true;
        out.source = base.dir.string();
    } else {
        out.model = model::subdivide(base.model, vertex_count);
        out.source = "subdivided from " + std::to_string(base.model.vertex_count()) + " vertices";
    }
    return out;
}

io::Scene scene_at_resolution(const pipeline::PairResult& pair,
                              const model::MorphableModel& model) {
    // At the job's own model the job's scene, eyes and mouth included; the parts do not carry
    // over to another topology.
    if (pair.photos[0].fit.mesh.vertices.rows() == model.vertex_count())
        return pair.scene;
    const auto head = [&](const Eigen::VectorXf& v, int n) -> Eigen::VectorXf {
        return v.head(std::min<Eigen::Index>(v.size(), n));
    };
    io::Scene scene = pair.scene;
    const Eigen::VectorXf alpha = head(pair.photos[0].identity, model.identity_count());
    for (int i = 0; i < 2; ++i) {
        const Eigen::VectorXf psi =
            head(pair.photos[std::size_t(i)].fit.expression, model.expression_count());
        (i == 0 ? scene.a : scene.b) = model.instance(alpha, psi).vertices;
    }
    scene.mouth_cap.resize(0, 3);
    scene.parts.clear();
    scene.triangles = model.triangles;
    scene.uvs = model.uvs;
    scene.framing = render::frame_meshes({&scene.a, &scene.b});
    return scene;
}

render::RenderOptions frame_render_options(const pipeline::MorphOptions& job) {
    render::RenderOptions options = job.still_render_options();
    options.samples = job.animation_samples;
    return options;
}

FrameWorkload::FrameWorkload(io::Scene scene, const render::RenderOptions& render_options)
    : engine_(std::move(scene)), render_options_(render_options) {
    render_options_.validate();
    engine_.frame(0.5f, frame_);
}

FrameWorkload::~FrameWorkload() = default;

void FrameWorkload::interpolate(float t) {
    engine_.vertices(t, frame_.vertices);
}

void FrameWorkload::interpolate_with_normals(float t) {
    engine_.mesh(t, frame_.vertices, frame_.normals);
}

void FrameWorkload::morph_texture(float t) {
    engine_.texture(t, frame_.texture);
}

render::Renderer& FrameWorkload::renderer() {
    if (!renderer_) {
        renderer_ = std::make_unique<render::Renderer>(render_options_);
        engine_.set_topology(*renderer_);
    }
    return *renderer_;
}

void FrameWorkload::render() {
    engine_.render(renderer(), frame_, render::front_view, rendered_);
}

void FrameWorkload::frame(float t) {
    interpolate_with_normals(t);
    morph_texture(t);
    render();
}

std::string FrameWorkload::gl_renderer() {
    return renderer().gl_renderer();
}

}  // namespace facetween::bench
