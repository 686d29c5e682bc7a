#include "facetween/morph/photo_morph.hpp"

#include <algorithm>
#include <cmath>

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

Image contact_sheet(const std::vector<Image>& frames, int columns, int cell_height) {
    if (frames.empty())
        fail(ErrorKind::usage, "contact sheet: no frames");
    if (columns < 1 || cell_height < 1)
        fail(ErrorKind::usage, "contact sheet: columns {} and cell height {} must be positive",
             columns, cell_height);
    for (const Image& f : frames)
        if (f.width != frames[0].width || f.height != frames[0].height || f.channels != 3 ||
            f.empty())
            fail(ErrorKind::usage,
                 "contact sheet: frames must be non-empty RGB images of one size");
    constexpr int gap = 4;
    const int cell_width =
        std::max(1, static_cast<int>(std::lround(static_cast<double>(cell_height) *
                                                 frames[0].width / frames[0].height)));
    const int count = static_cast<int>(frames.size());
    const int cols = std::min(columns, count);
    const int rows = (count + cols - 1) / cols;
    Image sheet(gap + cols * (cell_width + gap), gap + rows * (cell_height + gap), 3, 255);
    cv::Mat sheet_mat = io::mat_view(sheet);
    for (int i = 0; i < count; ++i) {
        const int x = gap + (i % cols) * (cell_width + gap),
                  y = gap + (i / cols) * (cell_height + gap);
        cv::Mat cell = sheet_mat(cv::Rect(x, y, cell_width, cell_height));
        cv::resize(io::mat_view(frames[static_cast<std::size_t>(i)]), cell, cell.size(), 0, 0,
                   cv::INTER_AREA);
    }
    return sheet;
}

}  // namespace facetween::morph
