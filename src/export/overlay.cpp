#include "facetween/export/overlay.hpp"

#include <algorithm>
#include <array>
#include <cmath>

#include <Eigen/Geometry>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"

namespace facetween::exporter {
namespace {

// ibug-68 polylines as 0-based [first, last] ranges, and whether each closes.
struct Run {
    int first, last;
    bool closed;
};
constexpr std::array<Run, 9> runs{{{0, 16, false},
                                   {17, 21, false},
                                   {22, 26, false},
                                   {27, 30, false},
                                   {30, 35, true},
                                   {36, 41, true},
                                   {42, 47, true},
                                   {48, 59, true},
                                   {60, 67, true}}};

}  // namespace

Image draw_landmarks(const Image& photo, const std::vector<FaceLandmarks>& faces) {
    Image out = photo;
    cv::Mat canvas = io::mat_view(out);
    for (const FaceLandmarks& face : faces) {
        const float size = std::max(face.box.width, face.box.height);
        const int thickness = std::max(1, static_cast<int>(size / 150.0f));
        const int radius = std::max(1, static_cast<int>(size / 90.0f));
        cv::rectangle(canvas, cv::Point(int(face.box.left), int(face.box.top)),
                      cv::Point(int(face.box.right()), int(face.box.bottom())),
                      cv::Scalar(255, 200, 0), thickness, cv::LINE_AA);
        for (const Run& run : runs) {
            std::vector<cv::Point> line;
            for (int i = run.first; i <= run.last; ++i) {
                line.emplace_back(cvRound(face.points[i].x() * 16),
                                  cvRound(face.points[i].y() * 16));
            }
            cv::polylines(canvas, line, run.closed, cv::Scalar(0, 220, 255), thickness, cv::LINE_AA,
                          4);
        }
        for (const auto& p : face.points) {
            cv::circle(canvas, cv::Point(cvRound(p.x() * 16), cvRound(p.y() * 16)), radius * 16,
                       cv::Scalar(255, 40, 40), cv::FILLED, cv::LINE_AA, 4);
        }
    }
    return out;
}

Image draw_fit_overlay(const Image& photo, const fit::PhotoFit& fit,
                       const FaceLandmarks& landmarks) {
    if (photo.empty() || photo.channels != 3)
        fail(ErrorKind::input, "fit overlay: expected a non-empty RGB photo, got {} x {} x {}",
             photo.width, photo.height, photo.channels);
    Image out = photo;
    cv::Mat canvas = io::mat_view(out);
    const Mesh& mesh = fit.mesh;
    const double eyes = (landmarks.points[ibug(37)] - landmarks.points[ibug(46)]).norm();
    const int thin = std::max(1, int(std::lround(eyes / 250.0)));
    const int dot = std::max(2, int(std::lround(eyes / 70.0)));
    constexpr int shift = 4;  // sub-pixel drawing: coordinates in 1/16 pixel
    const auto at = [](const Eigen::Vector3f& p) {
        return cv::Point(int(std::lround(p.x() * (1 << shift))),
                         int(std::lround(p.y() * (1 << shift))));
    };

    // Wireframe of the triangles facing the camera, blended over the photo.
    std::vector<cv::Point> projected(static_cast<std::size_t>(mesh.vertex_count()));
    for (Eigen::Index v = 0; v < mesh.vertex_count(); ++v) {
        const Eigen::Vector3f p = fit.camera.project(mesh.vertices.row(v).transpose());
        projected[std::size_t(v)] = at(p);
    }
    cv::Mat wire = canvas.clone();
    for (Eigen::Index f = 0; f < mesh.triangle_count(); ++f) {
        const int a = mesh.triangles(f, 0), b = mesh.triangles(f, 1), c = mesh.triangles(f, 2);
        const Eigen::Vector3f pa = mesh.vertices.row(a), pb = mesh.vertices.row(b),
                              pc = mesh.vertices.row(c);
        if ((pb - pa).cross(pc - pa).dot(fit.camera.towards_camera(pa)) <= 0)
            continue;
        const cv::Point corners[3] = {projected[std::size_t(a)], projected[std::size_t(b)],
                                      projected[std::size_t(c)]};
        for (int k = 0; k < 3; ++k)
            cv::line(wire, corners[k], corners[(k + 1) % 3], cv::Scalar(90, 200, 255), thin,
                     cv::LINE_AA, shift);
    }
    cv::addWeighted(wire, 0.3, canvas, 0.7, 0.0, canvas);

    // Detected landmarks (green) and the projections of their matched vertices (red).
    const auto& c = fit.correspondences;
    for (std::size_t i = 0; i < c.landmark.size(); ++i) {
        const Eigen::Vector2f& l = landmarks.points[std::size_t(c.landmark[i])];
        const Eigen::Vector3f target(l.x(), l.y(), 0.0f);
        const cv::Point model_point = projected[std::size_t(c.vertex[i])];
        cv::line(canvas, at(target), model_point, cv::Scalar(255, 60, 60), thin, cv::LINE_AA,
                 shift);
        cv::circle(canvas, model_point, dot * (1 << shift) / 2 + 1, cv::Scalar(255, 40, 40),
                   cv::FILLED, cv::LINE_AA, shift);
    }
    for (const Eigen::Vector2f& l : landmarks.points)
        cv::circle(canvas, at(Eigen::Vector3f(l.x(), l.y(), 0.0f)), dot * (1 << shift) / 2,
                   cv::Scalar(40, 230, 40), cv::FILLED, cv::LINE_AA, shift);
    return out;
}

}  // namespace facetween::exporter
