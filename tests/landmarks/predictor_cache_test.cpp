// The compact cache of dlib's shape predictor: the points it places are dlib's own, on every
// shared photo; a cache that is damaged, truncated or made from another file is not used (and is
// made again); the cache can be turned off; its pages can be released and come back on use.

#include <algorithm>
#include <fstream>

#include <dlib/image_processing.h>
#include <gtest/gtest.h>

#include "facetween/io/image_io.hpp"
#include "facetween/landmarks/detector.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {
namespace fs = std::filesystem;

/// Every photo of the shared pairs and singles folders.
std::vector<fs::path> shared_photos() {
    std::vector<fs::path> photos;
    for (const char* folder : {"pairs", "singles"}) {
        const fs::path dir = test::faces_dir() / folder;
        std::error_code ec;
        for (const auto& entry : fs::directory_iterator(dir, ec)) {
            const std::string ext = entry.path().extension().string();
            if (ext == ".jpg" || ext == ".png" || ext == ".gif" || ext == ".jpeg")
                photos.push_back(entry.path());
        }
    }
    std::sort(photos.begin(), photos.end());
    return photos;
}

TEST(PredictorCache, PlacesDlibsOwnPointsOnEveryPhoto) {
    const fs::path source = landmarks::default_predictor_path();
    FACETWEEN_REQUIRE_DATA(source);
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs");
    test::TempDir cache;
    const test::ScopedEnv env("FACETWEEN_PREDICTOR_CACHE", cache.path().string());
    const landmarks::LandmarkDetector first(source);  // reads the dlib file, writes the cache
    EXPECT_NE(first.load_note().find("written"), std::string::npos) << first.load_note();
    const landmarks::LandmarkDetector cached(source);
    EXPECT_NE(cached.load_note().find("compact cache"), std::string::npos) << cached.load_note();

    dlib::shape_predictor reference;
    dlib::deserialize(source.string()) >> reference;
    int faces = 0;
    for (const fs::path& path : shared_photos()) {
        const Image photo = io::load_image(path);
        for (const auto& [box, score] : cached.detect_boxes(photo)) {
            const FaceLandmarks ours = cached.place_landmarks(photo, box);
            dlib::array2d<dlib::rgb_pixel> image(photo.height, photo.width);
            for (int y = 0; y < photo.height; ++y)
                for (int x = 0; x < photo.width; ++x)
                    image[y][x] =
                        dlib::rgb_pixel(photo.at(x, y)[0], photo.at(x, y)[1], photo.at(x, y)[2]);
            const dlib::rectangle rect(std::lround(box.left), std::lround(box.top),
                                       std::lround(box.right()) - 1, std::lround(box.bottom()) - 1);
            const dlib::full_object_detection theirs = reference(image, rect);
            ASSERT_EQ(theirs.num_parts(), 68u);
            for (unsigned long i = 0; i < 68; ++i) {
                EXPECT_EQ(ours.points[i].x(), float(theirs.part(i).x())) << path << " point " << i;
                EXPECT_EQ(ours.points[i].y(), float(theirs.part(i).y())) << path << " point " << i;
            }
            EXPECT_EQ(first.place_landmarks(photo, box).points, ours.points) << path;
            ++faces;
        }
    }
    EXPECT_GE(faces, 20);
}

/// This process's resident memory in bytes (/proc/self/statm).
long resident_bytes() {
    std::ifstream statm("/proc/self/statm");
    long pages = 0, resident = 0;
    statm >> pages >> resident;
    return resident * 4096;
}

TEST(PredictorCache, ReleasedPagesLeaveTheProcessAndComeBackOnUse) {
    const fs::path source = landmarks::default_predictor_path();
    FACETWEEN_REQUIRE_DATA(source);
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs");
    test::TempDir cache;
    const test::ScopedEnv env("FACETWEEN_PREDICTOR_CACHE", cache.path().string());
    { const landmarks::LandmarkDetector writes_the_cache(source); }
    const landmarks::LandmarkDetector detector(source);
    const Image photo = io::load_image(test::faces_dir() / "pairs" / "london_001_neutral.jpg");
    const Rect box = detector.detect_boxes(photo).at(0).first;
    const FaceLandmarks before = detector.place_landmarks(photo, box);
    const long placed = resident_bytes();
    detector.release_pages();
    const long released = resident_bytes();
    // The placement mapped in a page of every tree (and the kernel its neighbours).
    EXPECT_GT(placed - released, 20l << 20) << placed << " -> " << released;
    EXPECT_EQ(detector.place_landmarks(photo, box).points, before.points);
    EXPECT_GT(resident_bytes(), released);
}

TEST(PredictorCache, ADamagedOrForeignCacheIsMadeAgainAndTheCacheCanBeOff) {
    const fs::path source = landmarks::default_predictor_path();
    FACETWEEN_REQUIRE_DATA(source);
    FACETWEEN_REQUIRE_DATA(test::faces_dir() / "pairs" / "london_001_neutral.jpg");
    const Image photo = io::load_image(test::faces_dir() / "pairs" / "london_001_neutral.jpg");
    test::TempDir cache;
    const test::ScopedEnv env("FACETWEEN_PREDICTOR_CACHE", cache.path().string());
    const FaceLandmarks expected =
        landmarks::LandmarkDetector(source).detect_largest(photo, "london_001").landmarks;
    // The predictor's cache and the face detector's.
    const std::vector<std::string> files = test::listing(cache.path());
    ASSERT_EQ(files.size(), 2u);
    const auto predictor = std::find_if(files.begin(), files.end(),
                                        [](const std::string& f) { return f.ends_with(".ftsp"); });
    ASSERT_NE(predictor, files.end());
    const fs::path file = cache.path() / *predictor;
    const std::string good = test::read_bytes(file);

    const std::vector<std::string> damaged = {
        good.substr(0, good.size() / 2),  // truncated
        good.substr(0, 40),               // a header cut short
        std::string(good).replace(good.size() / 3, 1, 1, char(good[good.size() / 3] ^ 0x40)),
        std::string(good).replace(8, 8, 8, '\0'),  // made from a file of another size
        "not a cache at all",
    };
    for (std::size_t i = 0; i < damaged.size(); ++i) {
        test::write_bytes(file, damaged[i]);
        const landmarks::LandmarkDetector again(source);
        EXPECT_NE(again.load_note().find("written"), std::string::npos)
            << "case " << i << ": " << again.load_note();
        EXPECT_EQ(again.detect_largest(photo, "london_001").landmarks.points, expected.points)
            << "case " << i;
        EXPECT_EQ(test::read_bytes(file), good) << "case " << i << ": the cache was not made again";
    }

    const test::ScopedEnv off("FACETWEEN_PREDICTOR_CACHE", "0");
    const landmarks::LandmarkDetector uncached(source);
    EXPECT_NE(uncached.load_note().find("cache off"), std::string::npos) << uncached.load_note();
    EXPECT_EQ(uncached.detect_largest(photo, "london_001").landmarks.points, expected.points);
}

}  // namespace
}  // namespace facetween
