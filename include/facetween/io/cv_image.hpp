#pragma once
// Conversions between facetween::Image and OpenCV's cv::Mat, for modules that use OpenCV inside.
// The channel order is kept as it is (RGB stays RGB): OpenCV functions that assume BGR
// (imwrite, cvtColor with BGR codes) must be told.

#include <opencv2/core.hpp>

#include "facetween/core/image.hpp"

namespace facetween::io {

/// A cv::Mat header over the pixels of `image` (no copy; valid while `image` lives unchanged).
inline cv::Mat mat_view(Image& image) {
    return cv::Mat(image.height, image.width, CV_8UC(image.channels), image.pixels.data());
}
inline cv::Mat mat_view(const Image& image) {
    return cv::Mat(image.height, image.width, CV_8UC(image.channels),
                   const_cast<std::uint8_t*>(image.pixels.data()));
}

/// A copy of an 8-bit, 1-4 channel cv::Mat as an Image (channel order unchanged).
inline Image image_from_mat(const cv::Mat& mat) {
    CV_Assert(mat.depth() == CV_8U && mat.channels() >= 1 && mat.channels() <= 4);
    Image image(mat.cols, mat.rows, mat.channels());
    cv::Mat view = mat_view(image);
    mat.copyTo(view);
    return image;
}

}  // namespace facetween::io
