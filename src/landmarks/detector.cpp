#include "facetween/landmarks/detector.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <mutex>

#include <dlib/image_processing.h>
#include <dlib/image_processing/frontal_face_detector.h>
#include <dlib/image_transforms.h>
#include <opencv2/imgproc.hpp>

#include "compact_predictor.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"

namespace facetween::landmarks {
namespace fs = std::filesystem;

/// A read-only dlib "generic image" over our Image (RGB, 3 channels), so dlib can run on it
/// without a copy. The accessors are found by argument-dependent lookup.
struct RgbView {
    const Image* image;
};
inline long num_rows(const RgbView& v) {
    return v.image->height;
}
inline long num_columns(const RgbView& v) {
    return v.image->width;
}
inline const void* image_data(const RgbView& v) {
    return v.image->pixels.data();
}
inline long width_step(const RgbView& v) {
    return static_cast<long>(v.image->row_stride());
}

}  // namespace facetween::landmarks

namespace dlib {
template <>
struct image_traits<facetween::landmarks::RgbView> {
    typedef rgb_pixel pixel_type;
};
}  // namespace dlib

namespace facetween::landmarks {

fs::path default_predictor_path() {
    if (const char* env = std::getenv("FACETWEEN_DLIB_MODEL"); env && *env)
        return env;
    return "/usr/share/dlib/shape_predictor_68_face_landmarks.dat";
}

struct LandmarkDetector::Impl {
    std::unique_ptr<detail::CompactPredictor> predictor;
    detail::LoadNote load_note;
    // dlib's object_detector keeps scratch state in operator(), so each thread gets its own copy.
    dlib::frontal_face_detector prototype = detail::load_face_detector();
    mutable std::mutex pool_mutex;
    mutable std::vector<std::unique_ptr<dlib::frontal_face_detector>> pool;

    std::unique_ptr<dlib::frontal_face_detector> take() const {
        std::lock_guard lock(pool_mutex);
        if (pool.empty())
            return std::make_unique<dlib::frontal_face_detector>(prototype);
        auto d = std::move(pool.back());
        pool.pop_back();
        return d;
    }
    void give(std::unique_ptr<dlib::frontal_face_detector> d) const {
        std::lock_guard lock(pool_mutex);
        pool.push_back(std::move(d));
    }
};

LandmarkDetector::LandmarkDetector(const fs::path& predictor_path)
    : impl_(std::make_unique<Impl>()) {
    std::error_code ec;
    if (!fs::is_regular_file(predictor_path, ec)) {
        fail(ErrorKind::model,
             "landmark model {} not found; install it with 'apt-get install libdlib-data' "
             "(scripts/setup.sh does) or set FACETWEEN_DLIB_MODEL",
             predictor_path.string());
    }
    // From the compact cache of the file when there is one (tens of milliseconds), else read
    // with dlib's deserializer (about a second) and the cache written for the next start.
    impl_->predictor = detail::load_predictor(predictor_path, &impl_->load_note);
    if (impl_->predictor->num_parts() != landmark_count) {
        fail(ErrorKind::model, "{} places {} points, expected the 68-point ibug model",
             predictor_path.string(), impl_->predictor->num_parts());
    }
}

const std::string& LandmarkDetector::load_note() const {
    return impl_->load_note.how;
}

LandmarkDetector::~LandmarkDetector() = default;
LandmarkDetector::LandmarkDetector(LandmarkDetector&&) noexcept = default;
LandmarkDetector& LandmarkDetector::operator=(LandmarkDetector&&) noexcept = default;

FaceLandmarks LandmarkDetector::place_landmarks(const Image& image, const Rect& box) const {
    if (image.channels != 3)
        fail(ErrorKind::internal, "place_landmarks needs an RGB image");
    const dlib::rectangle rect(std::lround(box.left), std::lround(box.top),
                               std::lround(box.right()) - 1, std::lround(box.bottom()) - 1);
    const dlib::full_object_detection shape = (*impl_->predictor)(RgbView{&image}, rect);
    FaceLandmarks face;
    face.box = box;
    for (unsigned long i = 0; i < shape.num_parts(); ++i) {
        face.points[i] = Eigen::Vector2f(static_cast<float>(shape.part(i).x()),
                                         static_cast<float>(shape.part(i).y()));
    }
    return face;
}

void LandmarkDetector::release_pages() const noexcept {
    impl_->predictor->release_pages();
}

std::vector<DetectedFace> LandmarkDetector::detect(const Image& image,
                                                   const DetectOptions& options) const {
    std::vector<DetectedFace> faces;
    for (const auto& [box, score] : detect_boxes(image, options))
        faces.push_back({place_landmarks(image, box), score});
    return faces;
}

void require_face(std::size_t faces_found, const std::string& name) {
    if (faces_found == 0)
        fail(ErrorKind::no_face, "no face found in {}", name);
}

LargestFace LandmarkDetector::detect_largest(const Image& image, const std::string& name,
                                             const DetectOptions& options) const {
    const std::vector<std::pair<Rect, double>> boxes = detect_boxes(image, options);
    require_face(boxes.size(), name);
    return {place_landmarks(image, boxes.front().first), boxes.size()};
}

std::vector<std::pair<Rect, double>> LandmarkDetector::detect_boxes(
    const Image& image, const DetectOptions& options) const {
    if (image.empty() || image.channels != 3)
        fail(ErrorKind::internal, "detect needs a non-empty RGB image");
    // Detection image: downscaled for speed on large photos.
    const double pixels = double(image.width) * image.height;
    double scale = 1.0;
    if (options.detect_max_pixels > 0 && pixels > options.detect_max_pixels) {
        scale = std::sqrt(options.detect_max_pixels / pixels);
    }
    // The detector runs on grey levels: HOG on colour takes the strongest gradient of three
    // channels, three times the work for the same faces.
    dlib::array2d<unsigned char> small;
    {
        const cv::Mat full = io::mat_view(image);
        // Grey first (a third of the bytes to resample), halvings by OpenCV's fast 2 x 2 area
        // path, then one area resampling to the final size.
        cv::Mat grey;
        cv::cvtColor(full, grey, cv::COLOR_RGB2GRAY);
        if (scale < 1.0) {
            const cv::Size target(std::max(1, int(std::lround(image.width * scale))),
                                  std::max(1, int(std::lround(image.height * scale))));
            while (grey.cols >= 2 * target.width && grey.rows >= 2 * target.height) {
                cv::resize(grey, grey, cv::Size(grey.cols / 2, grey.rows / 2), 0, 0,
                           cv::INTER_AREA);
            }
            if (grey.size() != target)
                cv::resize(grey, grey, target, 0, 0, cv::INTER_AREA);
            scale = double(grey.cols) / image.width;  // the scale actually applied
        }
        small.set_size(grey.rows, grey.cols);
        for (int y = 0; y < grey.rows; ++y)
            std::copy_n(grey.ptr<std::uint8_t>(y), grey.cols, &small[y][0]);
    }
    auto detector = impl_->take();
    std::vector<std::pair<double, dlib::rectangle>> found;  // score, box in full-resolution pixels
    dlib::array2d<unsigned char> work;
    dlib::assign_image(work, small);
    double work_scale = scale;
    for (int k = 0; k < options.upsample; ++k) {
        dlib::pyramid_up(work);
        work_scale *= 2.0;
    }
    for (int attempt = 0;; ++attempt) {
        std::vector<dlib::rect_detection> detections;
        (*detector)(work, detections, options.min_score);
        for (const auto& d : detections) {
            const dlib::rectangle& r = d.rect;
            const auto map = [&](long v) { return std::lround(v / work_scale); };
            found.emplace_back(d.detection_confidence,
                               dlib::rectangle(map(r.left()), map(r.top()), map(r.right() + 1) - 1,
                                               map(r.bottom() + 1) - 1));
        }
        if (!found.empty() || attempt >= options.retry_upsample)
            break;
        if (double(work.nr()) * work.nc() * 4.0 > options.retry_max_pixels)
            break;
        dlib::pyramid_up(work);
        work_scale *= 2.0;
    }
    impl_->give(std::move(detector));

    std::vector<std::pair<Rect, double>> boxes;
    boxes.reserve(found.size());
    for (const auto& [score, r] : found) {
        boxes.emplace_back(
            Rect{float(r.left()), float(r.top()), float(r.width()), float(r.height())}, score);
    }
    std::stable_sort(boxes.begin(), boxes.end(),
                     [](const auto& a, const auto& b) { return a.first.area() > b.first.area(); });
    return boxes;
}

}  // namespace facetween::landmarks
