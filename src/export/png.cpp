#include "facetween/export/png.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "facetween/io/files.hpp"

namespace facetween::exporter {

std::vector<std::uint8_t> encode_png(const Image& image) {
    if (image.empty() || (image.channels != 1 && image.channels != 3 && image.channels != 4) ||
        image.pixels.size() !=
            static_cast<std::size_t>(image.width) * image.height * image.channels)
        fail(ErrorKind::internal, "cannot encode a {} x {} image with {} channels as PNG",
             image.width, image.height, image.channels);
    cv::Mat bgr;
    const cv::Mat view = io::mat_view(image);
    if (image.channels == 3)
        cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
    else if (image.channels == 4)
        cv::cvtColor(view, bgr, cv::COLOR_RGBA2BGRA);
    else
        bgr = view;
    std::vector<std::uint8_t> out;
    bool ok = false;
    try {
        ok = cv::imencode(".png", bgr, out,
                          {cv::IMWRITE_PNG_COMPRESSION, 1, cv::IMWRITE_PNG_STRATEGY,
                           cv::IMWRITE_PNG_STRATEGY_RLE});
    } catch (const cv::Exception&) {
        ok = false;
    }
    if (!ok)
        fail(ErrorKind::internal, "encoding a {} x {} image as PNG failed", image.width,
             image.height);
    return out;
}

void write_png(const std::filesystem::path& path, const Image& image) {
    io::write_file_atomic(path, encode_png(image));
}

}  // namespace facetween::exporter
