#pragma once
// Conversions between facetween::Image and OpenCV's cv::Mat, for modules that use OpenCV inside.
// The channel order is kept as it is (RGB stays RGB): OpenCV functions that assume BGR
// (imwrite, cvtColor with BGR codes) must be told.
//
// Private to the build: the installed headers name no OpenCV type. Sources reach this header
// through the CMake target facetween::cv_private (src/io/CMakeLists.txt), which is neither
// installed nor exported.

#include <opencv2/core.hpp>

#include "facetween/core/error.hpp"
#include "facetween/core/image.hpp"

namespace facetween::io {

namespace detail {
/// Throws Error(internal) when `image` is not a consistent 1..4 channel image.
inline void check_image_shape(const Image& image) {
    if (image.width < 0 || image.height < 0 || image.channels < 1 || image.channels > 4 ||
        image.pixels.size() !=
            static_cast<std::size_t>(image.width) * image.height * image.channels) {
        fail(ErrorKind::internal, "inconsistent image: {} x {} x {} with {} bytes", image.width,
             image.height, image.channels, image.pixels.size());
    }
}
}  // namespace detail

/// A cv::Mat header over the pixels of `image` (no copy; valid while `image` lives unchanged).
/// Throws Error(internal) when the pixel buffer does not hold width * height * channels bytes.
inline cv::Mat mat_view(Image& image) {
    detail::check_image_shape(image);
    return cv::Mat(image.height, image.width, CV_8UC(image.channels), image.pixels.data());
}
inline cv::Mat mat_view(const Image& image) {
    detail::check_image_shape(image);
    return cv::Mat(image.height, image.width, CV_8UC(image.channels),
                   const_cast<std::uint8_t*>(image.pixels.data()));
}

/// A copy of an 8-bit, 1-4 channel, 2-D cv::Mat as an Image (channel order unchanged).
/// Throws Error(internal) for another depth, channel count or dimensionality.
inline Image image_from_mat(const cv::Mat& mat) {
    if (mat.dims > 2 || mat.depth() != CV_8U || mat.channels() < 1 || mat.channels() > 4)
        fail(ErrorKind::internal, "cannot convert a cv::Mat of type {} to an Image", mat.type());
    Image image(mat.cols, mat.rows, mat.channels());
    cv::Mat view = mat_view(image);
    mat.copyTo(view);
    return image;
}

}  // namespace facetween::io
