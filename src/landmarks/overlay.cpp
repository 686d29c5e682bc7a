#include "facetween/landmarks/overlay.hpp"

#include <algorithm>
#include <array>

#include <opencv2/imgproc.hpp>

#include "facetween/io/cv_image.hpp"

namespace facetween::landmarks {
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

}  // namespace facetween::landmarks
