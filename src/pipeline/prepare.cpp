#include "facetween/pipeline/prepare.hpp"

#include <algorithm>
#include <future>

#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/pipeline/face_parts.hpp"
#include "facetween/render/framing.hpp"
#include "stage_timer.hpp"

namespace facetween::pipeline {
namespace fs = std::filesystem;

namespace {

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

}  // namespace

IdentityMode parse_identity_mode(const std::string& name) {
    if (name == "shared")
        return IdentityMode::shared;
    if (name == "separate")
        return IdentityMode::separate;
    fail(ErrorKind::usage, "identity {}: expected 'shared' or 'separate'", name);
}

const char* identity_mode_name(IdentityMode mode) noexcept {
    return mode == IdentityMode::shared ? "shared" : "separate";
}

void PrepareOptions::validate() const {
    if (texture_size < 256 || texture_size > 4096)
        fail(ErrorKind::usage, "texture_size {}: expected 256..4096", texture_size);
    fit.validate();
    texture::ExtractOptions e = extract;
    e.size = texture_size;
    e.validate();
    fuse.validate();
    light.validate();
}

void load_photos(PairResult& pair, const std::array<fs::path, 2>& paths,
                 const CancelToken& cancel) {
    cancel.check();
    auto loaded = for_both([&](int i) { return io::load_image_with_warnings(paths[i]); });
    for (int i = 0; i < 2; ++i) {
        pair.photos[i].name = paths[i].string();
        pair.photos[i].photo = std::move(loaded[i].image);
        pair.photos[i].lens = loaded[i].lens;
        for (std::string& warning : loaded[i].warnings)
            pair.warnings.push_back(std::move(warning));
    }
}

void find_landmarks(const Resources& resources, PairResult& pair, const CancelToken& cancel) {
    cancel.check();
    std::array<std::vector<std::pair<Rect, double>>, 2> boxes;
    {
        StageTimer timer(pair.timings.detect);
        boxes = for_both(
            [&](int i) { return resources.detector().detect_boxes(pair.photos[i].photo); });
    }
    for (int i = 0; i < 2; ++i) {
        PhotoResult& photo = pair.photos[i];
        landmarks::require_face(boxes[i].size(), photo.name);
        photo.faces_found = boxes[i].size();
        photo.face_box = boxes[i][0].first;
        if (boxes[i].size() > 1)
            pair.warnings.push_back(fmt::format("{} faces found in {}; the largest is used",
                                                boxes[i].size(), photo.name));
    }
    cancel.check();
    StageTimer timer(pair.timings.landmarks);
    auto marks = for_both([&](int i) {
        return resources.detector().place_landmarks(pair.photos[i].photo, pair.photos[i].face_box);
    });
    for (int i = 0; i < 2; ++i)
        pair.photos[i].landmarks = std::move(marks[i]);
    // The predictor's pages leave the job's memory (65 MB of its peak, docs/BENCHMARKS.md); the
    // next pair's placement maps back what it reads in a few milliseconds.
    resources.detector().release_pages();
}

void fit_pair(const Resources& resources, PairResult& pair, const CancelToken& cancel) {
    cancel.check();
    StageTimer timer(pair.timings.fit);
    const PrepareOptions& options = pair.options;
    std::array<fit::PhotoInput, 2> inputs;
    for (int i = 0; i < 2; ++i) {
        const PhotoResult& p = pair.photos[i];
        inputs[i] = {p.landmarks, p.photo.width, p.photo.height,
                     io::focal_length_px(p.lens, p.photo.width, p.photo.height).value_or(0.0)};
    }
    if (options.identity == IdentityMode::shared) {
        fit::JointFit joint = resources.fitter().fit({inputs[0], inputs[1]}, options.fit);
        for (int i = 0; i < 2; ++i) {
            pair.photos[i].identity = joint.identity;
            pair.photos[i].fit = std::move(joint.photos[std::size_t(i)]);
        }
        const double worst = std::max(pair.photos[0].fit.nme_model, pair.photos[1].fit.nme_model);
        if (worst > different_people_nme) {
            pair.warnings.push_back(
                fmt::format("the shared-identity fit is poor (NME {:.3f} before refinement): the "
                            "photos may show two "
                            "different people; --identity separate fits each on its own",
                            worst));
        }
    } else {
        auto single =
            for_both([&](int i) { return resources.fitter().fit({inputs[i]}, options.fit); });
        for (int i = 0; i < 2; ++i) {
            pair.photos[i].identity = std::move(single[i].identity);
            pair.photos[i].fit = std::move(single[i].photos[0]);
        }
    }
}

namespace {

/// The light stage and the fusion in albedo space: each photo's light estimated and divided
/// out, photo B's albedo brought to photo A's exposure and white balance, the albedos fused into
/// scene.albedo_a / _b, and each photo's own light put back on them for scene.texture_a / _b.
texture::FusedTextures fuse_albedos(PairResult& pair, const texture::UvRaster& raster,
                                    const std::vector<int>& symmetry, const CancelToken& cancel) {
    texture::LightOptions options = pair.options.light;
    std::array<MatrixX3f, 2> normals;
    std::array<texture::ShadingMap, 2> shading;
    std::array<texture::ExtractedTexture, 2> albedo;
    for_both([&](int i) {
        normals[i] = texture::camera_normals(pair.photos[i].fit.mesh, pair.photos[i].fit.camera);
        return 0;
    });
    const auto estimate_both = [&](const texture::LightOptions& with) {
        return for_both([&](int i) {
            const PhotoResult& p = pair.photos[i];
            return texture::estimate_light(p.extracted, normals[i], p.fit.mesh, p.fit.camera,
                                           raster, with);
        });
    };
    // The transfer: as given, or chosen for the pair from both photos' fits read as sRGB and,
    // when a light comes from the side, as linear too (each photo fitted at most twice).
    std::array<texture::LightEstimate, 2> lights = estimate_both(options);
    if (options.transfer == texture::Transfer::automatic) {
        options.transfer = texture::Transfer::srgb;
        if (texture::linear_reading_needed(lights[0], lights[1])) {
            texture::LightOptions linear = options;
            linear.transfer = texture::Transfer::linear;
            std::array<texture::LightEstimate, 2> read_linear = estimate_both(linear);
            if (texture::choose_transfer(lights[0], lights[1], read_linear[0], read_linear[1]) ==
                texture::Transfer::linear) {
                options = linear;
                lights = std::move(read_linear);
            }
        }
    }
    for (int i = 0; i < 2; ++i)
        pair.photos[i].light = std::move(lights[i]);
    for_both([&](int i) {
        PhotoResult& p = pair.photos[i];
        shading[i] = texture::shading_map(p.light, normals[i], p.fit.mesh, raster, options);
        albedo[i] = texture::remove_light(p.extracted, shading[i], raster, options);
        return 0;
    });
    cancel.check();
    PhotoResult& b = pair.photos[1];
    b.albedo_gain = texture::match_albedo(albedo[0], albedo[1], raster);
    if (!b.albedo_gain.isOnes()) {
        texture::scale_albedo(albedo[1].color, b.albedo_gain);
        for (int c = 0; c < 3; ++c) {
            b.light.light.coefficients.col(c) /= b.albedo_gain[c];
            b.light.direct.coefficients.col(c) /= b.albedo_gain[c];
        }
    }
    texture::FusedTextures fused = texture::fuse_textures(
        albedo[0], albedo[1], raster, symmetry, pair.photos[0].fit.mesh, pair.options.fuse);
    cancel.check();
    io::Scene& scene = pair.scene;
    scene.albedo_a = std::move(fused.a);
    scene.albedo_b = std::move(fused.b);
    auto lit = for_both([&](int i) {
        const PhotoResult& p = pair.photos[i];
        return texture::apply_light(i == 0 ? scene.albedo_a : scene.albedo_b, shading[i], raster,
                                    options, p.albedo_gain.cwiseInverse());
    });
    scene.texture_a = std::move(lit[0]);
    scene.texture_b = std::move(lit[1]);
    for (int i = 0; i < 2; ++i) {
        scene.lights[i] = pair.photos[i].light.light;
        scene.light_frames[i] = pair.photos[i].fit.camera.rotation;
    }
    return fused;
}

}  // namespace

void make_textures(Resources& resources, PairResult& pair, const CancelToken& cancel) {
    cancel.check();
    StageTimer timer(pair.timings.texture);
    const PrepareOptions& options = pair.options;
    const texture::UvRaster& raster = resources.uv_raster(options.texture_size);
    const std::vector<int>& symmetry = resources.symmetry();
    texture::ExtractOptions extract = options.extract;
    extract.size = options.texture_size;
    auto extracted = for_both([&](int i) {
        const PhotoResult& p = pair.photos[i];
        return texture::extract_texture(p.photo, p.fit.mesh, p.fit.camera, raster, extract);
    });
    cancel.check();
    for (int i = 0; i < 2; ++i)
        pair.photos[i].extracted = std::move(extracted[i]);
    const Mesh& mesh_a = pair.photos[0].fit.mesh;
    io::Scene& scene = pair.scene;
    texture::FusedTextures fused;
    if (options.light.enabled) {
        fused = fuse_albedos(pair, raster, symmetry, cancel);
    } else {
        fused = texture::fuse_textures(pair.photos[0].extracted, pair.photos[1].extracted, raster,
                                       symmetry, mesh_a, options.fuse);
        scene.texture_a = std::move(fused.a);
        scene.texture_b = std::move(fused.b);
    }
    pair.texture = {fused.coverage_a, fused.coverage_b, fused.inpainted_a, fused.inpainted_b, {}};
    {
        const std::vector<float>& ca = pair.photos[0].extracted.confidence;
        const std::vector<float>& cb = pair.photos[1].extracted.confidence;
        std::vector<float> seen(ca.size());
        for (std::size_t i = 0; i < seen.size(); ++i)
            seen[i] = std::max(ca[i], cb[i]);
        auto fill = for_both([&](int i) {
            // The albedo where there is one: the detail itself, not darkened by the photo's light.
            const bool albedo = scene.has_albedo();
            return texture::measure_fill(i == 0 ? (albedo ? scene.albedo_a : scene.texture_a)
                                                : (albedo ? scene.albedo_b : scene.texture_b),
                                         seen, raster);
        });
        pair.texture.fill = {fill[0], fill[1]};
    }
    for (int i = 0; i < 2; ++i) {
        PhotoResult& p = pair.photos[i];
        p.uv_landmarks = texture::landmarks_in_uv(p.landmarks, p.fit.mesh, p.fit.camera);
    }

    scene.a = mesh_a.vertices;
    scene.b = pair.photos[1].fit.mesh.vertices;
    scene.triangles = mesh_a.triangles;
    scene.mouth_cap = resources.mouth_cap();
    scene.uvs = mesh_a.uvs;
    scene.uv_landmarks_a = pair.photos[0].uv_landmarks;
    scene.uv_landmarks_b = pair.photos[1].uv_landmarks;
    scene.framing = render::frame_meshes({&scene.a, &scene.b});
    add_face_parts(resources, pair);
}

namespace {

/// The stages after loading, with progress.
void run_stages(Resources& resources, PairResult& pair, const CancelToken& cancel,
                Progress& progress) {
    progress.begin_stage("detect");
    find_landmarks(resources, pair, cancel);
    progress.end_stage();
    progress.begin_stage("fit");
    fit_pair(resources, pair, cancel);
    progress.end_stage();
    progress.begin_stage("texture");
    make_textures(resources, pair, cancel);
    progress.end_stage();
}

}  // namespace

PairResult prepare(Resources& resources, const std::array<fs::path, 2>& paths,
                   const PrepareOptions& options, const CancelToken& cancel, Progress& progress) {
    options.validate();
    const auto start = Clock::now();
    PairResult pair;
    pair.options = options;
    progress.begin_stage("load");
    {
        StageTimer timer(pair.timings.load);
        load_photos(pair, paths, cancel);
    }
    progress.end_stage();
    run_stages(resources, pair, cancel, progress);
    pair.timings.total = ms_since(start);
    return pair;
}

PairResult prepare(Resources& resources, std::array<Image, 2> photos,
                   const std::array<std::string, 2>& names, const PrepareOptions& options,
                   const CancelToken& cancel, Progress& progress) {
    options.validate();
    const auto start = Clock::now();
    PairResult pair;
    pair.options = options;
    for (int i = 0; i < 2; ++i) {
        pair.photos[i].name = names[i];
        pair.photos[i].photo = std::move(photos[i]);
    }
    run_stages(resources, pair, cancel, progress);
    pair.timings.total = ms_since(start);
    return pair;
}

void release_stage_buffers(PairResult& pair) {
    for (PhotoResult& photo : pair.photos)
        photo.extracted = {};
}

}  // namespace facetween::pipeline
