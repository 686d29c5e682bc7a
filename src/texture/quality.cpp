#include "facetween/texture/quality.hpp"

#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "facetween/core/error.hpp"
#include "order_stats.hpp"

namespace facetween::texture {
FillQuality measure_fill(const Image& texture, const std::vector<float>& seen,
                         const UvRaster& raster) {
    const int size = raster.size;
    const std::size_t texels = static_cast<std::size_t>(size) * size;
    if (texture.width != size || texture.height != size || texture.channels != 3 ||
        seen.size() != texels)
        fail(ErrorKind::usage, "fill quality: the texture or its confidences are not {0} x {0}",
             size);
    // The high-passed luminance.
    cv::Mat luminance(size, size, CV_32F);
    for (std::size_t i = 0; i < texels; ++i) {
        const std::uint8_t* c = &texture.pixels[3 * i];
        luminance.ptr<float>()[i] = 0.299f * c[0] + 0.587f * c[1] + 0.114f * c[2];
    }
    const double sigma = 2.0 * size / 1024;
    cv::Mat blurred, detail, gx, gy;
    cv::GaussianBlur(luminance, blurred, cv::Size(), sigma);
    detail = luminance - blurred;
    cv::Sobel(detail, gx, CV_32F, 1, 0, 3);
    cv::Sobel(detail, gy, CV_32F, 0, 1, 3);

    // Texels near the face's UV border see the colour step to what lies outside it through the
    // blur and the gradients: they are left out.
    cv::Mat inside(size, size, CV_8U);
    for (std::size_t i = 0; i < texels; ++i)
        inside.data[i] = raster.covers(i) ? 255 : 0;
    const int margin = static_cast<int>(std::ceil(3 * sigma)) + 1;
    cv::erode(
        inside, inside,
        cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(2 * margin + 1, 2 * margin + 1)));
    const int tile = std::max(8, 32 * size / 1024);
    FillQuality q;
    double across = 0, along = 0;
    std::vector<double> filled_energy, seen_energy;
    for (int ty = 0; ty + tile <= size; ty += tile)
        for (int tx = 0; tx + tile <= size; tx += tile) {
            int face = 0, filled = 0, well = 0;
            double jxx = 0, jxy = 0, jyy = 0, energy_filled = 0, energy_seen = 0;
            for (int y = ty; y < ty + tile; ++y)
                for (int x = tx; x < tx + tile; ++x) {
                    const std::size_t i = static_cast<std::size_t>(y) * size + x;
                    if (inside.data[i] == 0)
                        continue;
                    ++face;
                    const double h = detail.ptr<float>()[i];
                    if (seen[i] < 0.5f) {
                        ++filled;
                        const double a = gx.ptr<float>()[i], b = gy.ptr<float>()[i];
                        jxx += a * a;
                        jxy += a * b;
                        jyy += b * b;
                        energy_filled += h * h;
                    } else if (seen[i] >= 0.7f) {
                        ++well;
                        energy_seen += h * h;
                    }
                }
            if (face == 0)
                continue;
            if (2 * filled >= face) {
                const double mean = 0.5 * (jxx + jyy),
                             spread = std::sqrt(0.25 * (jxx - jyy) * (jxx - jyy) + jxy * jxy);
                across += mean + spread;
                along += mean - spread;
                filled_energy.push_back(energy_filled / filled);
            } else if (2 * well >= face) {
                seen_energy.push_back(energy_seen / well);
            }
        }
    q.filled_tiles = static_cast<int>(filled_energy.size());
    q.seen_tiles = static_cast<int>(seen_energy.size());
    q.streak_ratio = along > 0 ? across / along : 0;
    const double skin = detail::median(seen_energy);
    q.detail_ratio = skin > 0 ? detail::median(filled_energy) / skin : 0;
    return q;
}

}  // namespace facetween::texture
