// The staged pipeline: prepare() in memory, the frame engine against the direct path (the mesh
// and texture morphs and the renderer called one by one, as the job called them before the
// engine), per-job cancellation, and the field names of the options' messages.

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/cancel.hpp"
#include "facetween/core/error.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "facetween/pipeline/frame_engine.hpp"
#include "facetween/pipeline/morph_job.hpp"
#include "facetween/pipeline/prepare.hpp"
#include "facetween/render/renderer.hpp"
#include "pipeline_resources.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

pipeline::Resources& resources() {
    return test::pipeline_resources();  // one load for the whole test binary
}

std::array<fs::path, 2> london(const char* number) {
    const fs::path dir = test::faces_dir() / "pairs";
    return {dir / fmt::format("london_{}_neutral.jpg", number),
            dir / fmt::format("london_{}_smile.jpg", number)};
}

/// A small pair: textures of 256.
const pipeline::PairResult& small_pair() {
    static const pipeline::PairResult pair = [] {
        pipeline::PrepareOptions options;
        options.texture_size = 256;
        return pipeline::prepare(resources(), london("001"), options);
    }();
    return pair;
}

pipeline::MorphOptions short_job() {
    pipeline::MorphOptions options;
    options.frames = 6;
    options.size = 64;
    options.texture_size = 256;
    options.gif = options.glb = options.meshes = false;
    return options;
}

/// Cancels `token` when stage `stage` begins, or at the `after`-th update of any stage.
class CancelAt : public Progress {
public:
    CancelAt(CancelToken token, std::string stage, int after = -1)
        : token_(std::move(token)), stage_(std::move(stage)), after_(after) {}
    void begin_stage(std::string_view name) override {
        if (name == stage_)
            token_.cancel();
    }
    void update(double) override {
        if (++updates_ == after_)
            token_.cancel();
    }

private:
    CancelToken token_;
    std::string stage_;
    int after_, updates_ = 0;
};

TEST(Prepare, MakesEverythingAFrameNeedsInMemory) {
    FACETWEEN_REQUIRE_DATA(london("001")[1]);
    const pipeline::PairResult& pair = small_pair();
    const io::Scene& scene = pair.scene;
    // The model's vertices, then the eyes' and the mouth's.
    const Eigen::Index model_vertices = resources().face_model().model.vertex_count();
    ASSERT_EQ(scene.parts.size(), 8u);
    EXPECT_EQ(scene.parts.front().first_vertex, model_vertices);
    EXPECT_EQ(scene.a.rows(), scene.parts.back().first_vertex + scene.parts.back().vertex_count);
    EXPECT_EQ(scene.b.rows(), scene.a.rows());
    EXPECT_EQ(scene.texture_a.width, 256);
    EXPECT_EQ(scene.uv_landmarks_a.size(), 68u);
    EXPECT_EQ(scene.mouth_cap.rows(), resources().mouth_cap().rows());
    EXPECT_GT(pair.texture.coverage(), 0.5);
    for (const pipeline::PhotoResult& p : pair.photos) {
        EXPECT_EQ(p.faces_found, 1u);
        EXPECT_GT(p.fit.nme_model, 0.0);
        EXPECT_LT(p.fit.nme_model, 0.05);
        EXPECT_EQ(p.identity, pair.photos[0].identity);  // shared identity
    }
    EXPECT_GT(pair.timings.fit, 0.0);
    EXPECT_GE(pair.timings.total, pair.timings.fit + pair.timings.texture);
}

TEST(FrameEngine, GivesTheFramesOfTheDirectPath) {
    FACETWEEN_REQUIRE_DATA(london("001")[1]);
    const io::Scene& scene = small_pair().scene;
    const pipeline::FrameEngine engine(scene, 128);
    const animate::MeshMorph mesh_morph(scene.a, scene.b, scene.triangles);
    // The parts' patches are held still by the texture morph.
    ASSERT_FALSE(scene.parts.empty());
    const std::vector<Eigen::Vector2f> fixed = io::part_patch_corners(scene.parts);
    const morph::TextureMorph texture_morph(scene.texture_a, scene.texture_b, scene.uv_landmarks_a,
                                            scene.uv_landmarks_b, {}, fixed);
    const morph::TextureMorph small_morph(pipeline::downscaled(scene.texture_a, 128),
                                          pipeline::downscaled(scene.texture_b, 128),
                                          scene.uv_landmarks_a, scene.uv_landmarks_b, {}, fixed);
    render::RenderOptions options;
    options.width = options.height = 96;
    render::Renderer direct(options), through_engine(options);
    // The skin, then the parts (the mouth's part in place of the cap).
    const Eigen::Index skin = scene.parts.front().first_triangle;
    MatrixX3i drawn(scene.triangles.rows(), 3);
    drawn << scene.triangles.topRows(skin), scene.triangles.bottomRows(drawn.rows() - skin);
    direct.set_topology(drawn, scene.uvs);
    engine.set_topology(through_engine);

    for (const float t : {0.0f, 0.37f, 1.0f}) {
        SCOPED_TRACE(t);
        MatrixX3f vertices(scene.a.rows(), 3), normals(scene.a.rows(), 3);
        mesh_morph.evaluate(t, vertices, normals);
        Image texture(scene.texture_a.width, scene.texture_a.height, 3), small(128, 128, 3);
        texture_morph.frame(t, texture);
        small_morph.frame(t, small);

        pipeline::Frame frame;
        engine.frame(t, frame);
        EXPECT_EQ(frame.vertices, vertices);
        EXPECT_EQ(frame.normals, normals);
        EXPECT_EQ(frame.texture.pixels, texture.pixels);
        Image playback;
        engine.texture(t, playback, pipeline::TextureDetail::playback);
        EXPECT_EQ(playback.width, 128);
        EXPECT_EQ(playback.pixels, small.pixels);

        Image expected, rendered;
        direct.set_texture(texture);
        direct.render(vertices, normals, render::side_view, scene.framing, expected);
        engine.render(through_engine, frame, render::side_view, rendered);
        EXPECT_EQ(rendered.pixels, expected.pixels);
    }
    // t = 0 and t = 1 are the end meshes themselves.
    pipeline::Frame frame;
    engine.frame(0.0f, frame);
    EXPECT_TRUE(frame.vertices.isApprox(scene.a));
    engine.frame(1.0f, frame);
    EXPECT_TRUE(frame.vertices.isApprox(scene.b));
}

TEST(FrameEngine, DrawsSeveralViewsOfAFrameWithOneUpload) {
    FACETWEEN_REQUIRE_DATA(london("001")[1]);
    const io::Scene& scene = small_pair().scene;
    const pipeline::FrameEngine engine(scene);
    render::RenderOptions options;
    options.width = options.height = 96;
    render::Renderer one_by_one(options), together(options);
    engine.set_topology(one_by_one);
    engine.set_topology(together);
    const render::View views[] = {render::front_view, render::side_view};
    for (const float t : {0.0f, 0.6f}) {
        SCOPED_TRACE(t);
        pipeline::Frame frame;
        engine.frame(t, frame);
        Image front, side, expected_front, expected_side;
        Image* const out[] = {&front, &side};
        engine.render(together, frame, views, out);
        engine.render(one_by_one, frame, views[0], expected_front);
        engine.render(one_by_one, frame, views[1], expected_side);
        EXPECT_EQ(front.pixels, expected_front.pixels);
        EXPECT_EQ(side.pixels, expected_side.pixels);
        EXPECT_NE(front.pixels, side.pixels);
    }
    pipeline::Frame frame;
    engine.frame(0.5f, frame);
    Image image;
    Image* const one[] = {&image};
    EXPECT_THROW(engine.render(together, frame, views, one), Error);
}

TEST(FrameEngine, RefusesAnInconsistentScene) {
    FACETWEEN_REQUIRE_DATA(london("001")[1]);
    io::Scene scene = small_pair().scene;
    scene.uvs.conservativeResize(10, 2);
    EXPECT_THROW(pipeline::FrameEngine{scene}, Error);
    scene = small_pair().scene;
    scene.uv_landmarks_b.pop_back();
    EXPECT_THROW(pipeline::FrameEngine{scene}, Error);
}

TEST(Cancel, AJobCancelledThroughItsTokenLeavesNothingAndTheNextOneRuns) {
    const auto photos = london("001");
    FACETWEEN_REQUIRE_DATA(photos[1]);
    test::TempDir dir;
    const fs::path out = dir / "nested" / "out";
    // Cancelled as the fit starts, in the middle of the animation, and before the job starts.
    for (const auto& [stage, after] : {std::pair{"fit", -1}, {"", 8}, {"", 0}}) {
        SCOPED_TRACE(std::string(stage) + " " + std::to_string(after));
        const CancelToken token;
        if (after == 0)
            token.cancel();
        CancelAt progress(token, stage, after);
        try {
            pipeline::run_morph(resources(), photos[0], photos[1], out, short_job(), progress,
                                token);
            FAIL() << "expected Cancelled";
        } catch (const Cancelled& e) {
            EXPECT_EQ(e.signal(), 0);
            EXPECT_STREQ(e.what(), "cancelled");
        }
        EXPECT_FALSE(fs::exists(out));
        EXPECT_EQ(test::listing(dir.path()), std::vector<std::string>{})
            << "the parents it created and its lock are gone too";
    }
    // A fresh token: the next job in this process runs normally.
    const pipeline::MorphResult result =
        pipeline::run_morph(resources(), photos[0], photos[1], out, short_job());
    EXPECT_TRUE(fs::is_regular_file(out / "report.json"));
    EXPECT_TRUE(fs::is_regular_file(out / "morph.mp4"));
    EXPECT_EQ(result.out, out);
}

TEST(Cancel, ATokenIsSharedByItsCopiesAndCountsOnce) {
    const CancelToken token;
    const CancelToken copy = token;  // NOLINT: the copy is the point
    EXPECT_FALSE(copy.cancelled());
    EXPECT_NO_THROW(copy.check());
    token.cancel(15);
    token.cancel(2);
    EXPECT_TRUE(copy.cancelled());
    EXPECT_EQ(copy.signal(), 15);
    try {
        copy.check();
        FAIL();
    } catch (const Cancelled& e) {
        EXPECT_EQ(e.signal(), 15);
        EXPECT_STREQ(e.what(), "interrupted by SIGTERM");
    }
    EXPECT_FALSE(CancelToken().cancelled()) << "a new token is not the old one";
}

TEST(Cancel, PrepareStopsAtItsNextStage) {
    const auto photos = london("001");
    FACETWEEN_REQUIRE_DATA(photos[1]);
    const CancelToken token;
    CancelAt progress(token, "texture");
    EXPECT_THROW(pipeline::prepare(resources(), photos, {}, token, progress), Cancelled);
}

TEST(StagedOutputs, WriteOutputsOfAPreparedPairMatchRunMorph) {
    FACETWEEN_REQUIRE_DATA(london("001")[1]);
    test::TempDir dir;
    pipeline::MorphOptions options = short_job();
    const pipeline::MorphResult written = pipeline::write_outputs(
        small_pair(), options, dir / "staged", resources().face_model(), {london("001")[0]});
    const pipeline::MorphResult job =
        pipeline::run_morph(resources(), london("001")[0], london("001")[1], dir / "job", options);
    EXPECT_EQ(written.files, job.files);
    auto report = [](const fs::path& out) {
        nlohmann::json r = nlohmann::json::parse(test::read_bytes(out / "report.json"));
        r.erase("timings_ms");
        for (auto& in : r["inputs"])
            in.erase("path");
        return r;
    };
    EXPECT_EQ(report(dir / "staged"), report(dir / "job"));
    EXPECT_EQ(test::read_bytes(dir / "staged" / "sheet.png"),
              test::read_bytes(dir / "job" / "sheet.png"));
}

TEST(Options, MessagesNameTheFields) {
    const auto message = [](const auto& options) {
        try {
            options.validate();
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::usage);
            return std::string(e.what());
        }
        return std::string("(valid)");
    };
    pipeline::MorphOptions options;
    options.frames = 1;
    EXPECT_EQ(message(options), "frames 1: expected 2..10000");
    options = {};
    options.texture_size = 100;
    EXPECT_EQ(message(options), "texture_size 100: expected 256..4096");
    options = {};
    options.fuse.full_confidence = 2;
    EXPECT_NE(message(options), "(valid)") << "the fusion's options are the job's";
    options = {};
    options.texture_morph.border_points_per_edge = 1000;
    EXPECT_NE(message(options), "(valid)") << "the texture morph's options are the job's";
    EXPECT_EQ(message(pipeline::MorphOptions{}), "(valid)");
}

}  // namespace
}  // namespace facetween
