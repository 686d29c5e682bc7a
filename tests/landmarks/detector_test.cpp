// Landmark detection on real photos: dlib's own reference points, and every photo of the pairs.

#include "facetween/landmarks/detector.hpp"

#include <cmath>
#include <fstream>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

/// One face of dlib's *_with_face_landmarks.xml: its box and 68 points.
struct XmlFace {
    Rect box;
    std::array<Eigen::Vector2f, 68> points;
};
struct XmlImage {
    std::string file;
    std::vector<XmlFace> faces;
};

std::vector<XmlImage> read_dlib_xml(const fs::path& path) {
    std::ifstream in(path);
    std::string line;
    std::vector<XmlImage> images;
    const std::regex image_re(R"(<image file='([^']+)')");
    const std::regex box_re(R"(<box top='(-?\d+)' left='(-?\d+)' width='(\d+)' height='(\d+)')");
    const std::regex part_re(R"(<part name='(\d+)' x='(-?\d+)' y='(-?\d+)')");
    std::smatch m;
    while (std::getline(in, line)) {
        if (std::regex_search(line, m, image_re)) {
            images.push_back({m[1], {}});
        } else if (std::regex_search(line, m, box_re)) {
            XmlFace face;
            face.box = {std::stof(m[2]), std::stof(m[1]), std::stof(m[3]), std::stof(m[4])};
            images.back().faces.push_back(face);
        } else if (std::regex_search(line, m, part_re)) {
            const int index = std::stoi(m[1]);
            images.back().faces.back().points.at(static_cast<std::size_t>(index)) = {
                std::stof(m[2]), std::stof(m[3])};
        }
    }
    return images;
}

const landmarks::LandmarkDetector& detector() {
    static const landmarks::LandmarkDetector instance;  // the 99 MB model, loaded once
    return instance;
}

float mean_distance(const FaceLandmarks& a, const std::array<Eigen::Vector2f, 68>& b) {
    float sum = 0;
    for (std::size_t i = 0; i < 68; ++i)
        sum += (a.points[i] - b[i]).norm();
    return sum / 68.0f;
}

TEST(Landmarks, MatchDlibReferencePointsOnEveryFace) {
    const fs::path dir = test::faces_dir() / "dlib";
    FACETWEEN_REQUIRE_DATA(dir / "testing_with_face_landmarks.xml");
    std::vector<XmlImage> images = read_dlib_xml(dir / "testing_with_face_landmarks.xml");
    for (auto& image : read_dlib_xml(dir / "training_with_face_landmarks.xml"))
        images.push_back(image);
    ASSERT_EQ(images.size(), 9u);
    int faces = 0;
    float worst = 0;
    for (const XmlImage& xml : images) {
        const Image photo = io::load_image(dir / xml.file);
        landmarks::DetectOptions options;
        options.upsample = 1;  // faces down to ~40 px, as dlib's own example detects them
        const auto found = detector().detect(photo, options);
        for (const XmlFace& face : xml.faces) {
            // The detection whose box centre is nearest to the reference box's centre.
            const Eigen::Vector2f centre(face.box.left + face.box.width / 2,
                                         face.box.top + face.box.height / 2);
            float best = 1e9f;
            const landmarks::DetectedFace* match = nullptr;
            for (const auto& f : found) {
                const Rect& b = f.landmarks.box;
                const float d =
                    (Eigen::Vector2f(b.left + b.width / 2, b.top + b.height / 2) - centre).norm();
                if (d < best)
                    best = d, match = &f;
            }
            ASSERT_NE(match, nullptr) << xml.file << ": no face detected";
            EXPECT_LT(best, face.box.width * 0.25f)
                << xml.file << ": no detection near the face at " << face.box.left << ","
                << face.box.top;
            const float error = mean_distance(match->landmarks, face.points);
            EXPECT_LE(error, 1.5f)
                << xml.file << " face at " << face.box.left << "," << face.box.top;
            worst = std::max(worst, error);
            if (std::getenv("FACETWEEN_TEST_VERBOSE"))
                std::printf("%s %.0f,%.0f w%.0f: %.3f px\n", xml.file.c_str(), face.box.left,
                            face.box.top, face.box.width, error);
            ++faces;
        }
    }
    RecordProperty("faces", faces);
    RecordProperty("worst_mean_px", std::to_string(worst));
    std::printf("dlib reference: %d faces, worst mean distance %.3f px\n", faces, worst);
    EXPECT_EQ(faces, 43);
}

TEST(Landmarks, FindAFaceInEveryPhotoOfThePairs) {
    const fs::path dir = test::faces_dir() / "pairs";
    FACETWEEN_REQUIRE_DATA(dir);
    int photos = 0, found = 0;
    for (const auto& entry : fs::directory_iterator(dir)) {
        const Image photo = io::load_image(entry.path());
        const auto faces = detector().detect(photo);
        ++photos;
        if (!faces.empty()) {
            ++found;
            // The points lie inside the photo and around the box.
            const Rect& box = faces[0].landmarks.box;
            for (const auto& p : faces[0].landmarks.points) {
                EXPECT_GT(p.x(), box.left - box.width * 0.3f) << entry.path();
                EXPECT_LT(p.x(), box.right() + box.width * 0.3f) << entry.path();
            }
        } else {
            ADD_FAILURE() << "no face found in " << entry.path();
        }
    }
    std::printf("pairs: faces found in %d of %d photos\n", found, photos);
    EXPECT_EQ(photos, 30);
}

TEST(Landmarks, NoFaceInLandscapeOrBlankImage) {
    const fs::path dir = test::faces_dir() / "bad";
    FACETWEEN_REQUIRE_DATA(dir);
    for (const char* name : {"nofaces_stim_mountains_640.jpg", "nofaces_faceapi_white.png"}) {
        const Image image = io::load_image(dir / name);
        EXPECT_TRUE(detector().detect(image).empty()) << name;
        try {
            detector().detect_largest(image, name);
            ADD_FAILURE() << name << ": detect_largest found a face";
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::no_face);
            EXPECT_EQ(std::string(e.what()), std::string("no face found in ") + name);
        }
    }
}

TEST(Landmarks, SeveralFacesComeLargestFirst) {
    const fs::path path = test::faces_dir() / "bad" / "multi2_3ddfa_trump_hillary.jpg";
    FACETWEEN_REQUIRE_DATA(path);
    const auto faces = detector().detect(io::load_image(path));
    ASSERT_EQ(faces.size(), 2u);
    EXPECT_GE(faces[0].landmarks.box.area(), faces[1].landmarks.box.area());
    // The largest alone: the same box and points as detect()'s first, and the count.
    const landmarks::LargestFace largest =
        detector().detect_largest(io::load_image(path), path.string());
    EXPECT_EQ(largest.faces_found, 2u);
    EXPECT_EQ(largest.landmarks.box.left, faces[0].landmarks.box.left);
    EXPECT_EQ(largest.landmarks.box.width, faces[0].landmarks.box.width);
    for (int k = 0; k < 68; ++k)
        EXPECT_EQ(largest.landmarks.points[k], faces[0].landmarks.points[k]) << k;
}

TEST(Landmarks, DownscaledDetectionKeepsFullResolutionPoints) {
    // The same photo at two scales: the points of the larger are twice those of the smaller.
    const fs::path path = test::faces_dir() / "pairs" / "london_005_neutral.jpg";
    FACETWEEN_REQUIRE_DATA(path);
    const Image full = io::load_image(path);
    Image half(full.width / 2, full.height / 2, 3);
    for (int y = 0; y < half.height; ++y)
        for (int x = 0; x < half.width; ++x)
            for (int c = 0; c < 3; ++c) {
                const int s = full.at(2 * x, 2 * y)[c] + full.at(2 * x + 1, 2 * y)[c] +
                              full.at(2 * x, 2 * y + 1)[c] + full.at(2 * x + 1, 2 * y + 1)[c];
                half.at(x, y)[c] = static_cast<std::uint8_t>((s + 2) / 4);
            }
    const auto a = detector().detect(full);
    const auto b = detector().detect(half);
    ASSERT_EQ(a.size(), 1u);
    ASSERT_EQ(b.size(), 1u);
    float sum = 0;
    for (std::size_t i = 0; i < 68; ++i) {
        sum += (a[0].landmarks.points[i] -
                (2.0f * b[0].landmarks.points[i] + Eigen::Vector2f(0.5f, 0.5f)))
                   .norm();
    }
    const float iod = (a[0].landmarks.points[ibug(37)] - a[0].landmarks.points[ibug(46)]).norm();
    EXPECT_LT(sum / 68.0f / iod, 0.02f);  // within 2% of the eye distance
}

TEST(Landmarks, MissingModelIsAModelError) {
    try {
        landmarks::LandmarkDetector missing("/nonexistent/shape_predictor.dat");
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::model);
        EXPECT_NE(std::string(e.what()).find("/nonexistent/shape_predictor.dat"),
                  std::string::npos);
    }
}

TEST(Landmarks, CorruptModelIsAModelError) {
    test::TempDir dir;
    test::write_bytes(dir / "bad.dat", "this is not a dlib model");
    try {
        landmarks::LandmarkDetector bad(dir / "bad.dat");
        FAIL() << "expected an error";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::model);
    }
}

}  // namespace
}  // namespace facetween
