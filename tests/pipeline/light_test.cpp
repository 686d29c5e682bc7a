// The light stage on real photos: the same face under two lights (Yale, lighting/) gives two
// albedos far closer to each other than the two photos' textures, the light comes from the side
// the photo was lit from, and a job without the stage fuses the photos' colours as before.
// With FACETWEEN_LIGHT_MONTAGE_DIR set, each subject's raw textures and albedos are written
// there side by side for looking at.

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <gtest/gtest.h>

#include "facetween/export/png.hpp"
#include "facetween/export/sheet.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/texture/light.hpp"
#include "pipeline_resources.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

pipeline::Resources& resources() {
    return test::pipeline_resources();  // one load for the whole test binary
}

/// Mean absolute difference (grey levels, all channels) between a and gain x b over the texels
/// both photos see with confidence >= 0.5, after the one gain that fits b to a best.
double difference_after_gain(const Image& a, const Image& b, const pipeline::PairResult& pair,
                             int& texels) {
    const auto& ca = pair.photos[0].extracted.confidence;
    const auto& cb = pair.photos[1].extracted.confidence;
    double ab = 0, bb = 0;
    std::vector<std::size_t> shared;
    for (std::size_t i = 0; i < ca.size(); ++i) {
        if (ca[i] < 0.5f || cb[i] < 0.5f)
            continue;
        shared.push_back(i);
        for (int c = 0; c < 3; ++c) {
            ab += double(a.pixels[3 * i + c]) * b.pixels[3 * i + c];
            bb += double(b.pixels[3 * i + c]) * b.pixels[3 * i + c];
        }
    }
    texels = int(shared.size());
    const double gain = bb > 0 ? ab / bb : 1;
    double sum = 0;
    for (const std::size_t i : shared)
        for (int c = 0; c < 3; ++c)
            sum += std::abs(a.pixels[3 * i + c] - gain * b.pixels[3 * i + c]);
    return shared.empty() ? 0 : sum / (3.0 * double(shared.size()));
}

class YaleLight : public testing::TestWithParam<const char*> {};

TEST_P(YaleLight, AlbedosOfOneFaceUnderTwoLightsAgree) {
    const fs::path dir = test::faces_dir() / "lighting";
    const std::string subject = GetParam();
    pipeline::PrepareOptions options;
    const pipeline::PairResult pair =
        pipeline::prepare(resources(),
                          {dir / fmt::format("yale_{}_leftlight.gif", subject),
                           dir / fmt::format("yale_{}_rightlight.gif", subject)},
                          options);
    const texture::UvRaster& raster = resources().uv_raster(options.texture_size);
    std::array<texture::ExtractedTexture, 2> albedo;
    for (int i = 0; i < 2; ++i) {
        const pipeline::PhotoResult& p = pair.photos[i];
        const MatrixX3f normals = texture::camera_normals(p.fit.mesh, p.fit.camera);
        texture::LightOptions light = options.light;
        light.transfer = p.light.transfer;  // the one the pipeline chose for the pair
        albedo[i] = texture::remove_light(
            p.extracted, texture::shading_map(p.light, normals, p.fit.mesh, raster, light), raster,
            light);
        EXPECT_GT(p.light.explained, 0.5) << p.name;
    }
    // "leftlight" is lit from the image's left (-x in the camera frame), "rightlight" from its
    // right.
    EXPECT_LT(pair.photos[0].light.light.direction().x(), -0.2f);
    EXPECT_GT(pair.photos[1].light.light.direction().x(), 0.2f);

    // The photos are values proportional to the light (a machine-vision camera): the pair's
    // transfer is found linear, and the albedos are compared in the photos' own scale (their
    // sRGB storage would compress the differences of the dark end).
    ASSERT_EQ(pair.photos[0].light.transfer, texture::Transfer::linear);
    ASSERT_EQ(pair.photos[1].light.transfer, texture::Transfer::linear);
    for (texture::ExtractedTexture& a : albedo)
        for (std::uint8_t& c : a.color.pixels)
            c = static_cast<std::uint8_t>(std::lround(255 * srgb_to_linear(c)));
    int texels = 0;
    const double raw = difference_after_gain(pair.photos[0].extracted.color,
                                             pair.photos[1].extracted.color, pair, texels);
    const double delit = difference_after_gain(albedo[0].color, albedo[1].color, pair, texels);
    std::fprintf(stderr,
                 "%s: %d texels both see well; raw textures %.2f, albedos %.2f grey levels "
                 "(ratio %.3f); light x %.2f / %.2f, explained %.2f / %.2f\n",
                 subject.c_str(), texels, raw, delit, delit / raw,
                 pair.photos[0].light.light.direction().x(),
                 pair.photos[1].light.light.direction().x(), pair.photos[0].light.explained,
                 pair.photos[1].light.explained);
    ASSERT_GT(texels, 50000);
    // Measured 0.376 (s01) and 0.562 (s14; glasses: their frames' shadows and the lenses'
    // reflections are not modelled); 0.394 / 0.560 with the shading's own direction for the
    // shadows (no refinement with them), 0.530 / 0.546 read as sRGB, 0.550 / 0.557 without the
    // cast shadows. The light issue's target is 0.35.
    EXPECT_LE(delit, 0.62 * raw);

    if (const char* out = std::getenv("FACETWEEN_LIGHT_MONTAGE_DIR")) {
        fs::create_directories(out);
        exporter::write_png(
            fs::path(out) / fmt::format("light_{}.png", subject),
            exporter::labelled_grid(
                {"texture A", "texture B", "albedo A", "albedo B", "fused albedo A", "photo A"},
                {pair.photos[0].extracted.color, pair.photos[1].extracted.color, albedo[0].color,
                 albedo[1].color, pair.scene.albedo_a, pair.scene.texture_a},
                400, 6));
    }
}

INSTANTIATE_TEST_SUITE_P(Subjects, YaleLight, testing::Values("s01", "s14"));

TEST(LightStage, OffFusesThePhotosAsTheyAre) {
    const fs::path dir = test::faces_dir() / "pairs";
    pipeline::PrepareOptions options;
    options.texture_size = 256;
    options.light.enabled = false;
    const pipeline::PairResult off = pipeline::prepare(
        resources(), {dir / "london_001_neutral.jpg", dir / "london_001_smile.jpg"}, options);
    EXPECT_FALSE(off.scene.has_albedo());
    options.light.enabled = true;
    const pipeline::PairResult on = pipeline::prepare(
        resources(), {dir / "london_001_neutral.jpg", dir / "london_001_smile.jpg"}, options);
    ASSERT_TRUE(on.scene.has_albedo());
    EXPECT_EQ(on.scene.albedo_a.width, 256);
    EXPECT_TRUE(on.photos[0].albedo_gain.isOnes());
    EXPECT_EQ(on.photos[0].light.transfer, texture::Transfer::srgb);  // a phone's JPEG
    EXPECT_GT(on.photos[1].albedo_gain.minCoeff(), 0.5f);
    EXPECT_LT(on.photos[1].albedo_gain.maxCoeff(), 2.0f);
    // Where photo A sees well, its photo texture is what it showed, light or no light stage.
    double difference = 0;
    int n = 0;
    const auto& confidence = on.photos[0].extracted.confidence;
    for (std::size_t i = 0; i < confidence.size(); ++i)
        if (confidence[i] >= 0.6f)
            for (int c = 0; c < 3; ++c, ++n)
                difference += std::abs(int(on.scene.texture_a.pixels[3 * i + c]) -
                                       int(on.photos[0].extracted.color.pixels[3 * i + c]));
    ASSERT_GT(n, 1000);
    EXPECT_LT(difference / n, 1.5) << "grey levels";
}

}  // namespace
}  // namespace facetween
