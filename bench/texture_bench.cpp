// Texture stage: UV raster, texture extraction from one photo, fusion of two textures, and one
// frame of the texture morph (docs/BENCHMARKS.md, "Texture extraction and texture morph").
//   build/bench/facetween_texture_bench [--benchmark_repetitions=5]
// The BM_OneThread_ variants run on one thread (cv::setNumThreads(1)): their CPU time is the
// work per core.
// Inputs: the SFM mean face (3448 vertices, 6736 triangles, its uvs) placed over a 1350 x 1350
// London photo with a hand-set camera (face about 620 pixels wide), and, for the morph, the
// model's landmark vertices as uv landmarks, moved by a few texels for the second texture.

#include <benchmark/benchmark.h>
#include <Eigen/Geometry>

#include <cmath>
#include <filesystem>
#include <vector>

#include <opencv2/core/utility.hpp>

#include "facetween/io/image_io.hpp"
#include "facetween/model/face_model.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/fuse.hpp"
#include "facetween/texture/light.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;

struct Scene {
    model::FaceModel face;
    Mesh mean;
    Image photo;
    PhotoCamera camera;
};

const Scene& scene() {
    static const Scene s = [] {
        Scene s;
        const fs::path shared = FACETWEEN_SHARED_DIR;
        s.face = model::load_face_model(shared / "models" / "sfm");
        s.mean = s.face.model.instance({}, {});
        s.photo = io::load_image(shared / "faces" / "pairs" / "london_001_neutral.jpg");
        const float width = s.mean.vertices.col(0).maxCoeff() - s.mean.vertices.col(0).minCoeff();
        s.camera.scale = 620.0f / width;
        s.camera.translation = {675.0f, 700.0f};
        return s;
    }();
    return s;
}

void BM_BuildUvRaster(benchmark::State& state) {
    const Scene& s = scene();
    for (auto _ : state)
        benchmark::DoNotOptimize(
            texture::build_uv_raster(s.mean, static_cast<int>(state.range(0))));
}
BENCHMARK(BM_BuildUvRaster)->Arg(1024)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_ExtractTexture(benchmark::State& state) {
    const Scene& s = scene();
    const int size = static_cast<int>(state.range(0));
    const texture::UvRaster raster = texture::build_uv_raster(s.mean, size);
    texture::ExtractOptions options;
    options.size = size;
    for (auto _ : state)
        benchmark::DoNotOptimize(
            texture::extract_texture(s.photo, s.mean, s.camera, raster, options));
}
BENCHMARK(BM_ExtractTexture)
    ->Arg(512)
    ->Arg(1024)
    ->Arg(2048)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_FuseTextures(benchmark::State& state) {
    const Scene& s = scene();
    const texture::UvRaster raster = texture::build_uv_raster(s.mean, 1024);
    const texture::ExtractedTexture a = texture::extract_texture(s.photo, s.mean, s.camera, raster);
    PhotoCamera turned = s.camera;
    turned.rotation = Eigen::AngleAxisf(0.4f, Eigen::Vector3f::UnitY()).toRotationMatrix();
    const texture::ExtractedTexture b = texture::extract_texture(s.photo, s.mean, turned, raster);
    const std::vector<int> symmetry = texture::build_symmetry_map(s.mean);
    texture::FuseOptions options;
    options.hole_fill =
        state.range(0) == 1 ? texture::HoleFill::telea : texture::HoleFill::pull_push;
    if (state.range(0) == 2)
        options.outlier_difference = 0;
    options.skin_detail = state.range(0) != 3 && state.range(0) != 4;
    options.seamless = state.range(0) != 4;
    for (auto _ : state)
        benchmark::DoNotOptimize(texture::fuse_textures(a, b, raster, symmetry, s.mean, options));
}
// Argument: 0 = pull-push hole filling (default), 1 = Telea inpainting, 2 = pull-push without
// the outlier test (FuseOptions::outlier_difference = 0), 3 = without the skin detail, 4 =
// without the skin detail and the seamless joins (the fusion before either).
BENCHMARK(BM_FuseTextures)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->Arg(3)
    ->Arg(4)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_TextureMorphFrame(benchmark::State& state) {
    const Scene& s = scene();
    const int size = static_cast<int>(state.range(0));
    const texture::UvRaster raster = texture::build_uv_raster(s.mean, size);
    texture::ExtractOptions options;
    options.size = size;
    const Image a = texture::extract_texture(s.photo, s.mean, s.camera, raster, options).color;
    std::vector<Eigen::Vector2f> uv_a, uv_b;
    for (std::size_t i = 0; i < s.face.landmarks.vertex.size(); ++i) {
        const Eigen::Vector2f uv = s.mean.uvs.row(s.face.landmarks.vertex[i]).transpose();
        uv_a.push_back(uv);
        uv_b.push_back(
            (uv + Eigen::Vector2f(0.004f * std::sin(3.0f * i), 0.004f * std::cos(5.0f * i)))
                .cwiseMax(0.0f)
                .cwiseMin(1.0f));
    }
    const morph::TextureMorph morph(a, a, uv_a, uv_b);
    Image out(size, size);
    float t = 0.05f;
    for (auto _ : state) {
        morph.frame(t, out);
        t = t > 0.9f ? 0.05f : t + 0.1f;
        benchmark::DoNotOptimize(out.pixels.data());
    }
}
BENCHMARK(BM_TextureMorphFrame)
    ->Arg(512)
    ->Arg(1024)
    ->Arg(2048)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// The light stage of one photo: its light estimated (Arg 0, as sRGB and as linear: the
/// automatic transfer), or its shading map made and divided out (1, the albedo), or put back on
/// an albedo (2).
void BM_Light(benchmark::State& state) {
    const Scene& s = scene();
    const texture::UvRaster raster = texture::build_uv_raster(s.mean, 1024);
    const texture::ExtractedTexture t = texture::extract_texture(s.photo, s.mean, s.camera, raster);
    const MatrixX3f normals = texture::camera_normals(s.mean, s.camera);
    const texture::LightEstimate e = texture::estimate_light(t, normals, s.mean, s.camera, raster);
    const texture::ShadingMap shading = texture::shading_map(e, normals, s.mean, raster);
    const texture::ExtractedTexture albedo = texture::remove_light(t, shading, raster);
    for (auto _ : state) {
        if (state.range(0) == 0) {
            benchmark::DoNotOptimize(texture::estimate_light(t, normals, s.mean, s.camera, raster));
        } else if (state.range(0) == 1) {
            benchmark::DoNotOptimize(
                texture::remove_light(t, texture::shading_map(e, normals, s.mean, raster), raster));
        } else {
            benchmark::DoNotOptimize(texture::apply_light(albedo.color, shading, raster));
        }
    }
}
BENCHMARK(BM_Light)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime();

// One shadow map: the mean face's visibility under a distant light 45 degrees to its left (the
// light search makes nine of these per photo lit from the side).
void BM_LightVisibility(benchmark::State& state) {
    const Scene& s = scene();
    const Eigen::Vector3f direction = Eigen::Vector3f(-1, 0.1f, 1).normalized();
    for (auto _ : state)
        benchmark::DoNotOptimize(texture::light_visibility(s.mean, s.camera, direction));
}
BENCHMARK(BM_LightVisibility)->Unit(benchmark::kMicrosecond)->UseRealTime();

/// The light of a fitted photo, as the pipeline makes it (prepare once, outside the timing):
/// Arg 0 London 001 (a frontal light: the shadows it casts are a sliver), Arg 1 Yale s01 lit
/// from the left (read as linear, as the pipeline chooses for that pair: the direction is
/// refined with the shadows the nose casts). Second arg 0: one estimate, with the transfer the
/// pipeline chose; 1: the photo's whole light stage under --transfer auto (the estimate read as
/// sRGB, and as linear too where a light of the pair comes from the side, then the shading map
/// and the albedo of the chosen reading).
void BM_LightFitted(benchmark::State& state) {
    static pipeline::Resources resources(fs::path(FACETWEEN_SHARED_DIR) / "models" / "sfm");
    const fs::path faces = fs::path(FACETWEEN_SHARED_DIR) / "faces";
    const bool side = state.range(0) == 1, whole_stage = state.range(1) == 1;
    const pipeline::PairResult pair =
        side ? pipeline::prepare(resources, {faces / "lighting" / "yale_s01_leftlight.gif",
                                             faces / "lighting" / "yale_s01_rightlight.gif"})
             : pipeline::prepare(resources, {faces / "pairs" / "london_001_neutral.jpg",
                                             faces / "pairs" / "london_001_smile.jpg"});
    const pipeline::PhotoResult& p = pair.photos[0];
    const texture::UvRaster& raster = resources.uv_raster(pair.options.texture_size);
    const MatrixX3f normals = texture::camera_normals(p.fit.mesh, p.fit.camera);
    texture::LightOptions chosen = pair.options.light;
    chosen.transfer = p.light.transfer;
    const auto estimate = [&](texture::Transfer transfer) {
        texture::LightOptions read = chosen;
        read.transfer = transfer;
        return texture::estimate_light(p.extracted, normals, p.fit.mesh, p.fit.camera, raster,
                                       read);
    };
    const bool both = texture::linear_reading_needed(pair.photos[0].light, pair.photos[1].light);
    for (auto _ : state) {
        if (!whole_stage) {
            benchmark::DoNotOptimize(estimate(chosen.transfer));
            continue;
        }
        texture::LightEstimate light = estimate(texture::Transfer::srgb);
        if (both) {
            texture::LightEstimate linear = estimate(texture::Transfer::linear);
            if (chosen.transfer == texture::Transfer::linear)
                light = std::move(linear);
        }
        const texture::ShadingMap map =
            texture::shading_map(light, normals, p.fit.mesh, raster, chosen);
        benchmark::DoNotOptimize(texture::remove_light(p.extracted, map, raster, chosen));
    }
    state.SetLabel(side ? "yale_s01_leftlight" : "london_001_neutral");
}
BENCHMARK(BM_LightFitted)
    ->ArgsProduct({{0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// The same work on one thread: its CPU time is the cost per core, independent of how busy the
/// machine's other core is.
void BM_OneThread_ExtractTexture(benchmark::State& state) {
    const int threads = cv::getNumThreads();
    cv::setNumThreads(1);
    BM_ExtractTexture(state);
    cv::setNumThreads(threads);
}
BENCHMARK(BM_OneThread_ExtractTexture)->Arg(1024)->Unit(benchmark::kMillisecond);

void BM_OneThread_FuseTextures(benchmark::State& state) {
    const int threads = cv::getNumThreads();
    cv::setNumThreads(1);
    BM_FuseTextures(state);
    cv::setNumThreads(threads);
}
BENCHMARK(BM_OneThread_FuseTextures)->Arg(0)->Unit(benchmark::kMillisecond);

void BM_OneThread_TextureMorphFrame(benchmark::State& state) {
    const int threads = cv::getNumThreads();
    cv::setNumThreads(1);
    BM_TextureMorphFrame(state);
    cv::setNumThreads(threads);
}
BENCHMARK(BM_OneThread_TextureMorphFrame)->Arg(1024)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
