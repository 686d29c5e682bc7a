#include "facetween/morph/photo_morph.hpp"

#include <utility>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/morph/delaunay.hpp"
#include "facetween/morph/texture_morph.hpp"

namespace facetween::morph {

PiecewiseAffineMorph make_photo_morph(const Image& a, const FaceLandmarks& landmarks_a,
                                      const Image& b, const FaceLandmarks& landmarks_b) {
    if (a.empty() || b.empty())
        fail(ErrorKind::usage, "photo morph: a photo is empty");
    if (a.channels != 3 || b.channels != 3)
        fail(ErrorKind::usage, "photo morph: photos must be RGB");
    Image b_sized = b;
    float sx = 1.0f, sy = 1.0f;
    if (b.width != a.width || b.height != a.height) {
        cv::Mat resized;
        cv::resize(io::mat_view(b), resized, cv::Size(a.width, a.height), 0, 0, cv::INTER_AREA);
        b_sized = io::image_from_mat(resized);
        sx = static_cast<float>(a.width) / b.width;
        sy = static_cast<float>(a.height) / b.height;
    }
    std::vector<Eigen::Vector2f> points_a, points_b;
    for (std::size_t i = 0; i < landmark_count; ++i) {
        points_a.push_back(landmarks_a.points[i]);
        // Pixel centres scale about the image corner (-0.5, -0.5).
        const Eigen::Vector2f p = landmarks_b.points[i];
        points_b.emplace_back((p.x() + 0.5f) * sx - 0.5f, (p.y() + 0.5f) * sy - 0.5f);
    }
    for (const Eigen::Vector2f& p : border_points(a.width, a.height, 1)) {
        points_a.push_back(p);
        points_b.push_back(p);
    }
    std::vector<Eigen::Vector2f> midway(points_a.size());
    for (std::size_t i = 0; i < midway.size(); ++i) {
        if (!points_a[i].allFinite() || !points_b[i].allFinite())
            fail(ErrorKind::usage, "photo morph: landmark {} is not finite", i);
        midway[i] = 0.5f * (points_a[i] + points_b[i]);
    }
    MatrixX3i triangles = delaunay_triangulation(midway);
    return PiecewiseAffineMorph(a, b_sized, std::move(points_a), std::move(points_b),
                                std::move(triangles));
}

}  // namespace facetween::morph
