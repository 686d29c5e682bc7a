// Tests of `facetween fit`: outputs and fit.json on a real pair, and the exit codes of its
// error paths (usage 2, input 3, no face 4, model 5).

#include <cmath>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;
using test::run_cli;

const fs::path pairs = test::faces_dir() / "pairs";

TEST(FitCli, WritesMeshesOverlaysAndFitJson) {
    FACETWEEN_REQUIRE_DATA(pairs / "london_005_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    test::TempDir dir;
    const auto r = run_cli({"fit", (pairs / "london_005_neutral.jpg").string(),
                            (pairs / "london_005_smile.jpg").string(), "-o", (dir / "out").string(),
                            "--model", test::model_dir().string(), "--identity-prior", "1.5"});
    ASSERT_EQ(r.exit_code, 0) << r.err;
    for (const char* name :
         {"photo_1.obj", "photo_1.mtl", "photo_1_fit.png", "photo_2.obj", "photo_2_fit.png"})
        EXPECT_TRUE(fs::exists(dir / "out" / name)) << name;
    const nlohmann::json doc = nlohmann::json::parse(test::read_bytes(dir / "out" / "fit.json"));
    EXPECT_EQ(doc["identity"].size(), 63u);
    EXPECT_EQ(doc["identity_prior_weight"].get<double>(), 1.5);
    ASSERT_EQ(doc["inputs"].size(), 2u);
    for (const auto& input : doc["inputs"]) {
        EXPECT_EQ(input["expression"].size(), 6u);
        EXPECT_TRUE(input["pose"].contains("yaw"));
        EXPECT_LE(input["fit"]["nme_model"].get<double>(), 0.03);
        EXPECT_LE(input["fit"]["nme"].get<double>(), 0.012);
        EXPECT_GE(input["fit"]["landmark_error_px"].get<double>(), 0.0);
        // The model's landmarks in the photo: 68, null where the model has no vertex, and
        // their mean distance to the detected points over the outer-eye-corner distance is the
        // nme_model the fit reports.
        const auto& projected = input["fit"]["projected_landmarks"];
        const auto& detected = input["landmarks"];
        ASSERT_EQ(projected.size(), 68u);
        double sum = 0;
        int count = 0;
        for (std::size_t k = 0; k < 68; ++k) {
            if (projected[k].is_null())
                continue;
            sum += std::hypot(projected[k][0].get<double>() - detected[k][0].get<double>(),
                              projected[k][1].get<double>() - detected[k][1].get<double>());
            ++count;
        }
        EXPECT_EQ(count, 66);
        const double eyes =
            std::hypot(detected[36][0].get<double>() - detected[45][0].get<double>(),
                       detected[36][1].get<double>() - detected[45][1].get<double>());
        EXPECT_NEAR(sum / count / eyes, input["fit"]["nme_model"].get<double>(), 1e-5);
    }
    EXPECT_EQ(doc["inputs"][0]["path"], (pairs / "london_005_neutral.jpg").string());
    // OBJ: 1-based faces with uvs and normals.
    const std::string obj = test::read_bytes(dir / "out" / "photo_1.obj");
    EXPECT_NE(obj.find("\nvt "), std::string::npos);
    EXPECT_NE(obj.find("\nvn "), std::string::npos);
    const std::size_t face_line = obj.find("\nf ");
    ASSERT_NE(face_line, std::string::npos);
    EXPECT_NE(obj.substr(face_line, 40).find("/"), std::string::npos);
}

TEST(FitCli, ErrorPathsGiveTheDocumentedExitCodes) {
    FACETWEEN_REQUIRE_DATA(pairs / "london_005_neutral.jpg");
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    test::TempDir dir;
    const std::string photo = (pairs / "london_005_neutral.jpg").string();
    const std::string model = test::model_dir().string();
    // Model folder without the files: 5.
    fs::create_directories(dir / "empty");
    auto r =
        run_cli({"fit", photo, "-o", (dir / "o1").string(), "--model", (dir / "empty").string()});
    EXPECT_EQ(r.exit_code, 5) << r.err;
    EXPECT_NE(r.err.find("facetween: error:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("scripts/setup.sh"), std::string::npos) << r.err;
    // Corrupt (truncated) shape model: 5, naming the file.
    fs::create_directories(dir / "bad");
    for (const auto& entry : fs::directory_iterator(test::model_dir()))
        if (entry.is_regular_file())
            fs::copy_file(entry.path(), dir / "bad" / entry.path().filename());
    const std::string shape = test::read_bytes(test::model_dir() / "sfm_shape_3448.bin");
    fs::permissions(dir / "bad" / "sfm_shape_3448.bin",
                    fs::perms::owner_read | fs::perms::owner_write);
    test::write_bytes(dir / "bad" / "sfm_shape_3448.bin", shape.substr(0, 100000));
    r = run_cli({"fit", photo, "-o", (dir / "o2").string(), "--model", (dir / "bad").string()});
    EXPECT_EQ(r.exit_code, 5) << r.err;
    EXPECT_NE(r.err.find("sfm_shape_3448.bin"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir / "o2"));
    // Missing photo: 3.
    r = run_cli(
        {"fit", (dir / "missing.jpg").string(), "-o", (dir / "o3").string(), "--model", model});
    EXPECT_EQ(r.exit_code, 3) << r.err;
    // No face: 4.
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "bad" / "nofaces_stim_mountains_640.jpg");
    r = run_cli({"fit", (test::faces_dir() / "bad" / "nofaces_stim_mountains_640.jpg").string(),
                 "-o", (dir / "o4").string(), "--model", model});
    EXPECT_EQ(r.exit_code, 4) << r.err;
    // A negative or non-numeric identity prior: 2, naming the option, before anything is read.
    for (const char* weight : {"-1", "heavy"}) {
        r = run_cli({"fit", photo, "-o", (dir / "o8").string(), "--model", model,
                     "--identity-prior", weight});
        EXPECT_EQ(r.exit_code, 2) << weight << ": " << r.err;
        EXPECT_NE(r.err.find("--identity-prior"), std::string::npos) << r.err;
        EXPECT_FALSE(fs::exists(dir / "o8"));
    }
    // Wrong number of landmark files: 2; a .pts with 67 points: 3.
    r = run_cli({"fit", photo, "-o", (dir / "o5").string(), "--model", model, "--landmarks",
                 "a.pts", "b.pts"});
    EXPECT_EQ(r.exit_code, 2) << r.err;
    std::string pts = "version: 1\nn_points: 67\n{\n";
    for (int i = 0; i < 67; ++i)
        pts += std::to_string(100 + i) + " " + std::to_string(200 + (i * 7) % 50) + "\n";
    pts += "}\n";
    test::write_bytes(dir / "short.pts", pts);
    r = run_cli({"fit", photo, "-o", (dir / "o6").string(), "--model", model, "--landmarks",
                 (dir / "short.pts").string()});
    EXPECT_EQ(r.exit_code, 3) << r.err;
    EXPECT_NE(r.err.find("67"), std::string::npos) << r.err;
    // Landmarks far outside the photo: 3.
    std::string far = "version: 1\nn_points: 68\n{\n";
    for (int i = 0; i < 68; ++i)
        far += std::to_string(90000 + i) + " " + std::to_string(200 + (i * 7) % 50) + "\n";
    far += "}\n";
    test::write_bytes(dir / "far.pts", far);
    r = run_cli({"fit", photo, "-o", (dir / "o7").string(), "--model", model, "--landmarks",
                 (dir / "far.pts").string()});
    EXPECT_EQ(r.exit_code, 3) << r.err;
    EXPECT_NE(r.err.find("outside"), std::string::npos) << r.err;
}

TEST(FitCli, ThePhoneCloseUpIsFittedWithAPinhole) {
    const fs::path photo = test::faces_dir() / "distance" / "stim_zoom_30cm.jpg";
    FACETWEEN_REQUIRE_DATA(photo);
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    test::TempDir dir;
    const std::string model = test::model_dir().string();
    const auto camera_of = [&](const std::string& name, std::vector<std::string> extra) {
        std::vector<std::string> args = {"fit",     photo.string(), "-o", (dir / name).string(),
                                         "--model", model};
        args.insert(args.end(), extra.begin(), extra.end());
        const auto r = run_cli(args);
        EXPECT_EQ(r.exit_code, 0) << r.err;
        const nlohmann::json doc = nlohmann::json::parse(test::read_bytes(dir / name / "fit.json"));
        return doc["inputs"][0]["camera"];
    };
    // The default (auto): a pinhole, the focal length estimated (no EXIF), the face within
    // about 30 cm of the lens (measured 238 mm to the model's origin).
    const nlohmann::json automatic = camera_of("auto", {});
    EXPECT_EQ(automatic["model"], "perspective");
    EXPECT_EQ(automatic["focal_source"], "estimated");
    EXPECT_GT(automatic["distance_mm"].get<double>(), 150.0);
    EXPECT_LT(automatic["distance_mm"].get<double>(), 350.0);
    EXPECT_NEAR(automatic["focal_px"].get<double>() / automatic["distance_mm"].get<double>(),
                automatic["scale"].get<double>(), 1e-3);
    // As eos: no pinhole figures.
    const nlohmann::json ortho = camera_of("ortho", {"--camera", "orthographic"});
    EXPECT_EQ(ortho["model"], "orthographic");
    EXPECT_FALSE(ortho.contains("focal_px"));
    // A given lens is kept.
    const nlohmann::json given =
        camera_of("given", {"--camera", "perspective", "--focal-mm", "26"});
    EXPECT_EQ(given["focal_source"], "option");
    EXPECT_NEAR(given["focal_35mm"].get<double>(), 26.0, 1e-3);
    // A camera or a lens that is none: 2, naming the flag, nothing written.
    for (const std::vector<std::string>& bad : {std::vector<std::string>{"--camera", "fisheye"},
                                                {"--focal-mm", "2"},
                                                {"--focal-mm", "wide"}}) {
        std::vector<std::string> args = {"fit",     photo.string(), "-o", (dir / "bad").string(),
                                         "--model", model};
        args.insert(args.end(), bad.begin(), bad.end());
        const auto r = run_cli(args);
        EXPECT_EQ(r.exit_code, 2) << bad[1] << ": " << r.err;
        EXPECT_NE(r.err.find(bad[0]), std::string::npos) << r.err;
        EXPECT_FALSE(fs::exists(dir / "bad"));
    }
}

}  // namespace
}  // namespace facetween
