#include "facetween/pipeline/bench.hpp"

#include <algorithm>
#include <cstring>
#include <filesystem>

#include "facetween/animate/interpolate.hpp"
#include "facetween/core/error.hpp"
#include "facetween/model/subdivide.hpp"

namespace facetween::pipeline::bench {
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

PreparedPair prepare_pair(Resources& resources, const std::array<Image, 2>& photos,
                          const std::array<std::string, 2>& names, int texture_size) {
    PreparedPair pair;
    for (int i = 0; i < 2; ++i) {
        pair.landmarks[i] = resources.detector().detect_largest(photos[i], names[i]).landmarks;
        pair.inputs.push_back({pair.landmarks[i], photos[i].width, photos[i].height});
    }
    pair.fit = resources.fitter().fit(pair.inputs);
    const texture::UvRaster& raster = resources.uv_raster(texture_size);
    texture::ExtractOptions options;
    options.size = texture_size;
    for (int i = 0; i < 2; ++i) {
        const fit::PhotoFit& f = pair.fit.photos[std::size_t(i)];
        pair.extracted[i] = texture::extract_texture(photos[i], f.mesh, f.camera, raster, options);
        pair.uv_landmarks[i] = texture::landmarks_in_uv(pair.landmarks[i], f.mesh, f.camera);
    }
    pair.fused = texture::fuse_textures(pair.extracted[0], pair.extracted[1], raster,
                                        resources.symmetry(), pair.fit.photos[0].mesh);
    return pair;
}

FrameInputs frame_inputs(const PreparedPair& pair, const model::MorphableModel& model) {
    const auto head = [&](const Eigen::VectorXf& v, int n) -> Eigen::VectorXf {
        return v.head(std::min<Eigen::Index>(v.size(), n));
    };
    FrameInputs inputs;
    const Eigen::VectorXf alpha = head(pair.fit.identity, model.identity_count());
    for (int i = 0; i < 2; ++i) {
        const Eigen::VectorXf psi =
            head(pair.fit.photos[std::size_t(i)].expression, model.expression_count());
        (i == 0 ? inputs.a : inputs.b) = model.instance(alpha, psi).vertices;
    }
    inputs.triangles = model.triangles;
    inputs.uvs = model.uvs;
    inputs.texture_a = pair.fused.a;
    inputs.texture_b = pair.fused.b;
    inputs.uv_landmarks_a = pair.uv_landmarks[0];
    inputs.uv_landmarks_b = pair.uv_landmarks[1];
    return inputs;
}

FrameWorkload::FrameWorkload(FrameInputs inputs, const render::RenderOptions& render_options)
    : morph_(std::move(inputs.a), std::move(inputs.b), inputs.triangles),
      triangles_(std::move(inputs.triangles)),
      uvs_(std::move(inputs.uvs)),
      texture_morph_(inputs.texture_a, inputs.texture_b, inputs.uv_landmarks_a,
                     inputs.uv_landmarks_b),
      render_options_(render_options),
      framing_(render::frame_meshes({&morph_.a(), &morph_.b()})),
      vertices_(morph_.vertex_count(), 3),
      normals_(morph_.vertex_count(), 3),
      texture_(inputs.texture_a.width, inputs.texture_a.height, 3) {
    if (uvs_.rows() != morph_.vertex_count())
        fail(ErrorKind::internal, "FrameWorkload: {} uvs for {} vertices", uvs_.rows(),
             morph_.vertex_count());
    render_options_.validate();
    morph_.evaluate(0.5f, vertices_, normals_);
    texture_morph_.frame(0.5f, texture_);
}

FrameWorkload::~FrameWorkload() = default;

void FrameWorkload::interpolate(float t) {
    animate::interpolate_vertices(morph_.a(), morph_.b(), t, vertices_);
}

void FrameWorkload::interpolate_with_normals(float t) {
    morph_.evaluate(t, vertices_, normals_);
}

void FrameWorkload::morph_texture(float t) {
    texture_morph_.frame(t, texture_);
}

render::Renderer& FrameWorkload::renderer() {
    if (!renderer_) {
        renderer_ = std::make_unique<render::Renderer>(render_options_);
        renderer_->set_topology(triangles_, uvs_);
    }
    return *renderer_;
}

void FrameWorkload::render() {
    render::Renderer& r = renderer();
    r.set_texture(texture_);
    r.render(vertices_, normals_, render::front_view, framing_, rendered_);
}

void FrameWorkload::frame(float t) {
    interpolate_with_normals(t);
    morph_texture(t);
    render();
}

std::string FrameWorkload::gl_renderer() {
    return renderer().gl_renderer();
}

}  // namespace facetween::pipeline::bench
