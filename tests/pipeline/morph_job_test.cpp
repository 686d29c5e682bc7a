// The main job end to end on real photo pairs: every output written and valid, and the odd
// inputs a user will try (the same photo twice, two people, very different sizes, no face,
// an OUT that cannot be written or already exists).

#include "facetween/pipeline/morph_job.hpp"

#include <cstdio>
#include <fstream>
#include <memory>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/io/obj.hpp"
#include "pipeline_resources.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

pipeline::Resources& resources() {
    return test::pipeline_resources();  // one load for the whole test binary
}

fs::path pair_photo(const std::string& name) {
    return test::faces_dir() / "pairs" / name;
}

/// Options for a short job: 4 frames; no GIF, GLB or OBJ sequence.
pipeline::MorphOptions short_job() {
    pipeline::MorphOptions options;
    options.frames = 4;
    options.gif = options.glb = options.meshes = false;
    return options;
}

/// Runs a shell command, returning its stdout (and its exit status in `status`).
std::string run(const std::string& command, int* status = nullptr) {
    std::string out;
    FILE* pipe = ::popen(command.c_str(), "r");
    if (!pipe)
        return out;
    char buffer[4096];
    std::size_t n;
    while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0)
        out.append(buffer, n);
    const int rc = ::pclose(pipe);
    if (status)
        *status = rc;
    return out;
}

bool have_program(const std::string& name) {
    int status = 0;
    run("command -v " + name + " >/dev/null 2>&1", &status);
    return status == 0;
}

#define REQUIRE_TOOL(condition, what)                                     \
    do {                                                                  \
        if (!(condition)) {                                               \
            if (test::in_ci())                                            \
                FAIL() << what << " is missing under CI=true";            \
            GTEST_SKIP() << what << " is missing (run scripts/setup.sh)"; \
        }                                                                 \
    } while (0)

nlohmann::json read_json(const fs::path& path) {
    return nlohmann::json::parse(test::read_bytes(path));
}

/// Asserts every file of the output folder contract and checks each one's content.
void check_outputs(const fs::path& out, const pipeline::MorphOptions& options) {
    for (const char* name : {"report.json", "sheet.png", "morph.mp4", "morph.gif", "morph.glb",
                             "landmarks_a.png", "landmarks_b.png", "fit_a.png", "fit_b.png"}) {
        ASSERT_TRUE(fs::is_regular_file(out / name)) << out / name;
        EXPECT_GT(fs::file_size(out / name), 100u) << name;
    }
    // report.json carries every field of ARCHITECTURE.md.
    const nlohmann::json report = read_json(out / "report.json");
    ASSERT_EQ(report["inputs"].size(), 2u);
    for (const auto& in : report["inputs"]) {
        for (const char* key : {"path", "faces_found", "landmarks", "pose", "expression", "fit"}) {
            EXPECT_TRUE(in.contains(key)) << key;
        }
        EXPECT_EQ(in["landmarks"].size(), 68u);
        EXPECT_EQ(in["expression"].size(), 6u);
        for (const char* key : {"yaw", "pitch", "roll"})
            EXPECT_TRUE(in["pose"].contains(key));
        EXPECT_GT(in["fit"]["landmark_error_px"].get<double>(), 0.0);
        EXPECT_LT(in["fit"]["nme"].get<double>(), 0.02);
    }
    EXPECT_EQ(report["identity"].size(), 63u);
    EXPECT_EQ(report["model"]["vertices"], 3448);
    // The share of the face's UV area sampled from a photo (the rest mirrored or inpainted),
    // samples in the photo's deep or cast shadow counting less (0.715 without the light stage,
    // 0.679 with it before cast shadows, 0.610 with them: the light comes from the upper left
    // at 75 degrees from the camera and shadows 30 % of the samples).
    EXPECT_GE(report["texture"]["coverage"].get<double>(), 0.58);
    // What no photo saw well has skin detail, not streaks or smear (texture/quality.hpp):
    // measured 1.83 / 1.68 and 0.87 / 0.81 with the skin detail; 4.78 and 0.08-0.10 without.
    for (int i = 0; i < 2; ++i) {
        EXPECT_LE(report["texture"]["fill_streak_ratio"][i].get<double>(), 2.0) << i;
        EXPECT_GE(report["texture"]["fill_detail_ratio"][i].get<double>(), 0.5) << i;
        EXPECT_LE(report["texture"]["fill_detail_ratio"][i].get<double>(), 2.0) << i;
    }
    for (const char* key : {"load", "detect", "landmarks", "fit", "texture", "morph", "render",
                            "encode", "total", "wait_encoder", "encoder_tail", "stills_tail"}) {
        EXPECT_GE(report["timings_ms"][key].get<double>(), 0.0) << key;
    }
    // The job's thread's waits lie within its time.
    const auto& timings = report["timings_ms"];
    EXPECT_LE(timings["wait_encoder"].get<double>() + timings["encoder_tail"].get<double>() +
                  timings["stills_tail"].get<double>(),
              timings["total"].get<double>());
    EXPECT_TRUE(report.contains("version"));

    // The sheet: 11 columns of views, two rows.
    const Image sheet = io::load_image(out / "sheet.png");
    EXPECT_GT(sheet.width, sheet.height);

    // The video: H.264, yuv420p, every frame.
    if (have_program("ffprobe")) {
        const std::string probe =
            run("ffprobe -v error -select_streams v:0 -count_frames -show_entries "
                "stream=codec_name,pix_fmt,nb_read_frames,width,height -of json '" +
                (out / "morph.mp4").string() + "'");
        const auto stream = nlohmann::json::parse(probe)["streams"][0];
        EXPECT_EQ(stream["codec_name"], "h264");
        EXPECT_EQ(stream["pix_fmt"], "yuv420p");
        EXPECT_EQ(std::stoi(stream["nb_read_frames"].get<std::string>()), options.frames);
        EXPECT_EQ(stream["width"], options.size * int(options.views.size()));
    } else {
        ADD_FAILURE_AT(__FILE__, __LINE__) << "ffprobe missing";
    }

    // The GLB passes the Khronos validator with no error.
    const fs::path validator = FACETWEEN_VALIDATOR;
    if (have_program("node") &&
        fs::exists(validator.parent_path() / "node_modules" / "gltf-validator")) {
        int status = 0;
        const std::string text = run(
            "node '" + validator.string() + "' '" + (out / "morph.glb").string() + "'", &status);
        EXPECT_EQ(status, 0) << text;
        const auto validation = nlohmann::json::parse(text, nullptr, false);
        if (!validation.is_discarded() && validation.contains("issues")) {
            EXPECT_EQ(validation["issues"]["numErrors"], 0) << text;
        }
    } else if (test::in_ci()) {
        ADD_FAILURE() << "node or the glTF validator is missing under CI=true";
    }

    // The key-frame meshes reload: the model's vertices, then the parts' (each an object).
    for (const char* stem : {"t0.0", "t0.5", "t1.0"}) {
        const fs::path obj = out / "meshes" / (std::string(stem) + ".obj");
        const Mesh mesh = io::read_obj(obj);
        EXPECT_GT(mesh.vertex_count(), 3448) << stem;
        EXPECT_GT(mesh.triangle_count(), 6736) << stem;
        const std::string text = test::read_bytes(obj);
        for (const char* object : {"face", "eye_right", "lids_right", "eye_left", "lids_left",
                                   "mouth", "teeth_upper", "teeth_lower", "tongue"})
            EXPECT_NE(text.find(std::string("\no ") + object + "\n"), std::string::npos)
                << stem << ": " << object;
        EXPECT_TRUE(fs::exists(out / "meshes" / "textures" / (std::string(stem) + ".png"))) << stem;
    }
}

class LondonPairs : public ::testing::TestWithParam<std::string> {};

TEST_P(LondonPairs, EveryOutputIsWrittenAndValid) {
    const fs::path a = pair_photo(GetParam() + "_neutral.jpg"),
                   b = pair_photo(GetParam() + "_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    FACETWEEN_REQUIRE_DATA(b);
    test::TempDir dir;
    pipeline::MorphOptions options;
    const auto result = pipeline::run_morph(resources(), a, b, dir / "out", options);
    EXPECT_EQ(result.out, dir / "out");
    check_outputs(dir / "out", options);
    std::printf("%s: NME %.4f / %.4f, coverage %.3f, total %.0f ms\n", GetParam().c_str(),
                result.nme[0], result.nme[1], result.coverage, result.timings.total);
    // Nothing but OUT was left in its parent (no staging folder).
    int entries = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir.path()))
        ++entries;
    EXPECT_EQ(entries, 1);
}

INSTANTIATE_TEST_SUITE_P(Pairs, LondonPairs,
                         ::testing::Values("london_001", "london_005", "london_006", "london_021",
                                           "london_025", "london_042"));

TEST(MorphJob, EyesClosedPair) {
    const fs::path a = pair_photo("webcam_A_eyes_open.jpg"),
                   b = pair_photo("webcam_A_eyes_closed.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    pipeline::MorphOptions options;
    options.frames = 12;
    pipeline::run_morph(resources(), a, b, dir / "out", options);
    check_outputs(dir / "out", options);
}

TEST(MorphJob, SamePhotoTwiceIsAStillAnimation) {
    const fs::path a = pair_photo("london_021_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    pipeline::MorphOptions options;
    options.frames = 4;
    options.gif = options.glb = false;
    pipeline::run_morph(resources(), a, a, dir / "out", options);
    const Mesh first = io::read_obj(dir / "out" / "meshes" / "t0.0.obj");
    const Mesh last = io::read_obj(dir / "out" / "meshes" / "t1.0.obj");
    EXPECT_LT((first.vertices - last.vertices).cwiseAbs().maxCoeff(), 1e-3f);
}

TEST(MorphJob, TwoDifferentPeopleWorkAndWarnWhenTheSharedFitIsPoor) {
    const fs::path a = pair_photo("london_001_neutral.jpg"), b = pair_photo("london_042_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    pipeline::MorphOptions options = short_job();
    const auto result = pipeline::run_morph(resources(), a, b, dir / "out", options);
    const nlohmann::json report = read_json(dir / "out" / "report.json");
    const double worst = std::max(report["inputs"][0]["fit"]["nme_model"].get<double>(),
                                  report["inputs"][1]["fit"]["nme_model"].get<double>());
    std::printf("two people: shared-identity NME before refinement %.4f, %zu warning(s)\n", worst,
                result.warnings.size());
    EXPECT_EQ(!result.warnings.empty(), worst > 0.045);
    // Each its own identity, as in the paper, also works.
    options.identity = pipeline::IdentityMode::separate;
    pipeline::run_morph(resources(), a, b, dir / "separate", options);
    const nlohmann::json separate = read_json(dir / "separate" / "report.json");
    EXPECT_EQ(separate["identity_mode"], "separate");
    EXPECT_EQ(separate["inputs"][1]["identity"].size(), 63u);
}

TEST(MorphJob, PhotosOfVeryDifferentSizes) {
    const fs::path a = pair_photo("london_005_neutral.jpg"), b = pair_photo("london_005_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    // B at a quarter of the resolution (338 x 338).
    const Image full = io::load_image(b);
    Image small(full.width / 4, full.height / 4, 3);
    for (int y = 0; y < small.height; ++y)
        for (int x = 0; x < small.width; ++x)
            for (int c = 0; c < 3; ++c)
                small.at(x, y)[c] = full.at(4 * x + 2, 4 * y + 2)[c];
    io::save_image(dir / "small.png", small);
    pipeline::MorphOptions options = short_job();
    const auto result =
        pipeline::run_morph(resources(), a, dir / "small.png", dir / "out", options);
    EXPECT_LT(result.nme[1], 0.02);
    EXPECT_GE(result.coverage, 0.7);
}

TEST(MorphJob, TightGreyscaleCrops) {
    // 150 x 150 greyscale crops: the fitted mesh reaches past the photo's top and bottom, which
    // is no reason to refuse the pair; what is cut off is filled.
    const fs::path a = pair_photo("faceapi_raj1.png"), b = pair_photo("faceapi_raj2.png");
    FACETWEEN_REQUIRE_DATA(a);
    FACETWEEN_REQUIRE_DATA(b);
    test::TempDir dir;
    pipeline::MorphOptions options = short_job();
    const auto result = pipeline::run_morph(resources(), a, b, dir / "out", options);
    std::printf("face-api.js crops: coverage %.3f\n", result.coverage);
    EXPECT_GT(result.coverage, 0.5);
    EXPECT_TRUE(fs::exists(dir / "out" / "sheet.png"));
    EXPECT_TRUE(fs::exists(dir / "out" / "report.json"));
}

TEST(MorphJob, NoFaceInBLeavesNoOutput) {
    const fs::path a = pair_photo("london_005_neutral.jpg");
    const fs::path b = test::faces_dir() / "bad" / "nofaces_stim_mountains_640.jpg";
    FACETWEEN_REQUIRE_DATA(b);
    test::TempDir dir;
    try {
        pipeline::run_morph(resources(), a, b, dir / "out");
        FAIL() << "expected no_face";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::no_face);
        EXPECT_NE(std::string(e.what()).find(b.string()), std::string::npos);
    }
    EXPECT_TRUE(fs::is_empty(dir.path())) << "a partial or staging folder was left behind";
}

TEST(MorphJob, ExistingOutputIsKeptUnlessForced) {
    const fs::path a = pair_photo("london_025_neutral.jpg"), b = pair_photo("london_025_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    pipeline::MorphOptions options;
    options.frames = 3;
    options.gif = options.glb = options.meshes = options.video = false;
    const auto output_error = [&] {
        try {
            pipeline::run_morph(resources(), a, b, dir / "out", options);
        } catch (const Error& e) {
            return e.kind() == ErrorKind::output;
        }
        return false;
    };
    // A folder of the user's: refused, with or without force.
    fs::create_directories(dir / "out");
    test::write_bytes(dir / "out" / "keep.txt", "earlier result");
    EXPECT_TRUE(output_error());
    options.force = true;
    EXPECT_TRUE(output_error()) << "force replaces only a folder facetween wrote";
    EXPECT_EQ(test::read_bytes(dir / "out" / "keep.txt"), "earlier result");
    fs::remove_all(dir / "out");
    // The job's own OUT: kept without force, replaced with it.
    options.force = false;
    pipeline::run_morph(resources(), a, b, dir / "out", options);
    EXPECT_TRUE(output_error());
    options.force = true;
    const auto before = fs::last_write_time(dir / "out" / "report.json");
    pipeline::run_morph(resources(), a, b, dir / "out", options);
    EXPECT_TRUE(fs::exists(dir / "out" / "report.json"));
    EXPECT_GE(fs::last_write_time(dir / "out" / "report.json"), before);
}

TEST(MorphJob, PerJobFitOptionsTakeEffect) {
    const fs::path a = pair_photo("london_005_neutral.jpg"), b = pair_photo("london_005_smile.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    pipeline::MorphOptions options = short_job();
    options.size = 64;
    options.texture_size = 256;
    options.video = false;
    std::vector<nlohmann::json> reports;
    for (const double weight : {0.2, 50.0}) {  // two jobs, one Resources
        options.fit.identity_prior_weight = weight;
        const fs::path out = dir / fmt::format("out_{}", weight);
        pipeline::run_morph(resources(), a, b, out, options);
        reports.push_back(nlohmann::json::parse(test::read_bytes(out / "report.json")));
        EXPECT_EQ(reports.back()["fit"]["identity_prior_weight"].get<double>(), weight);
    }
    const auto first = reports[0]["identity"].get<std::vector<double>>();
    const auto second = reports[1]["identity"].get<std::vector<double>>();
    ASSERT_EQ(first.size(), second.size());
    double norm_first = 0, norm_second = 0;
    for (std::size_t k = 0; k < first.size(); ++k)
        norm_first += first[k] * first[k], norm_second += second[k] * second[k];
    EXPECT_GT(norm_first, 4 * norm_second) << "a strong prior keeps the identity near the mean";
}

TEST(MorphJob, UnwritableOutputIsAnOutputError) {
    const fs::path a = pair_photo("london_025_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(a);
    test::TempDir dir;
    test::write_bytes(dir / "file", "x");
    try {
        pipeline::run_morph(resources(), a, a, dir / "file" / "out");
        FAIL() << "expected an output error";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::output);
    }
}

TEST(MorphJob, BadOptionsAreUsageErrors) {
    pipeline::MorphOptions options;
    options.frames = 1;
    EXPECT_THROW(options.validate(), Error);
    options = {};
    options.texture_size = 100;
    EXPECT_THROW(options.validate(), Error);
    options = {};
    options.views.clear();
    EXPECT_THROW(options.validate(), Error);
    EXPECT_THROW(pipeline::parse_identity_mode("other"), Error);
}

}  // namespace
}  // namespace facetween
