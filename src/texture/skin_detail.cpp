#include "skin_detail.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <random>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "order_stats.hpp"

namespace facetween::texture::detail {
namespace {

struct Patch {
    int x = 0, y = 0;  // top-left texel
};

/// The well-seen skin patches of side `side` on a grid of step side / 2: trust 1 and inside the
/// face throughout, their mean fine-detail energy within [0.5, 2] x the median's.
std::vector<Patch> skin_patches(const std::uint8_t* colour, const std::uint8_t* low,
                                const std::vector<float>& trust, const UvRaster& raster, int side) {
    const int size = raster.size;
    std::vector<Patch> patches;
    std::vector<double> energy;
    for (int y = 0; y + side <= size; y += side / 2)
        for (int x = 0; x + side <= size; x += side / 2) {
            bool seen = true;
            double e = 0;
            for (int v = y; v < y + side && seen; ++v) {
                const std::size_t row = static_cast<std::size_t>(v) * size;
                for (int u = x; u < x + side; ++u) {
                    const std::size_t i = row + u;
                    if (!raster.covers(i) || trust[i] < 1.0f) {
                        seen = false;
                        break;
                    }
                    for (int c = 0; c < 3; ++c) {
                        const int h = int(colour[3 * i + c]) - int(low[3 * i + c]);
                        e += h * h;
                    }
                }
            }
            if (seen) {
                patches.push_back({x, y});
                energy.push_back(e);
            }
        }
    if (patches.empty())
        return patches;
    const double median = detail::median(energy);
    std::vector<Patch> skin;
    for (std::size_t k = 0; k < patches.size(); ++k)
        if (energy[k] >= 0.5 * median && energy[k] <= 2 * median)
            skin.push_back(patches[k]);
    return skin;
}

}  // namespace

void synthesise_skin_detail(Image& color, const std::vector<float>& trust, const UvRaster& raster,
                            std::uint32_t seed) {
    const int size = raster.size;
    const std::size_t texels = static_cast<std::size_t>(size) * size;
    cv::Mat image(size, size, CV_8UC3, color.pixels.data()), blurred;
    cv::GaussianBlur(image, blurred, cv::Size(), 3.0 * size / 1024);  // 8-bit: fixed point, fast
    const std::uint8_t* const colour = color.pixels.data();
    const std::uint8_t* const low = blurred.ptr<std::uint8_t>();

    const int side = std::max(8, 32 * size / 1024) & ~1;
    const std::vector<Patch> skin = skin_patches(colour, low, trust, raster, side);
    if (skin.size() < 4)
        return;

    // The synthesised detail: Hann-windowed patches at half-patch steps over every patch that
    // holds a texel of low trust; sum of w x detail and of w^2.
    std::vector<float> detail(texels * 3, 0.0f), weight2(texels, 0.0f);
    std::vector<float> window(static_cast<std::size_t>(side));
    for (int k = 0; k < side; ++k)
        window[std::size_t(k)] = float(std::pow(std::sin(std::numbers::pi * (k + 0.5) / side), 2));
    std::mt19937 random(seed);
    std::uniform_int_distribution<std::size_t> pick(0, skin.size() - 1);
    for (int y = -side / 2; y < size; y += side / 2)
        for (int x = -side / 2; x < size; x += side / 2) {
            bool needed = false;
            for (int v = std::max(0, y); v < std::min(size, y + side) && !needed; ++v)
                for (int u = std::max(0, x); u < std::min(size, x + side); ++u) {
                    const std::size_t i = static_cast<std::size_t>(v) * size + u;
                    if (raster.covers(i) && trust[i] < 1.0f) {
                        needed = true;
                        break;
                    }
                }
            if (!needed)
                continue;
            // The nearest in UV of eight random skin patches: cheek detail for the cheek.
            Patch best = skin[pick(random)];
            double best_distance = std::hypot(best.x - x, best.y - y);
            for (int n = 1; n < 8; ++n) {
                const Patch& p = skin[pick(random)];
                const double d = std::hypot(p.x - x, p.y - y);
                if (d < best_distance)
                    best = p, best_distance = d;
            }
            for (int dv = 0; dv < side; ++dv) {
                const int v = y + dv;
                if (v < 0 || v >= size)
                    continue;
                const std::size_t from = static_cast<std::size_t>(best.y + dv) * size + best.x;
                const std::size_t to = static_cast<std::size_t>(v) * size;
                for (int du = std::max(0, -x); du < side && x + du < size; ++du) {
                    const float w = window[std::size_t(dv)] * window[std::size_t(du)];
                    const std::size_t s_i = from + du, t_i = to + x + du;
                    for (int c = 0; c < 3; ++c)
                        detail[3 * t_i + c] +=
                            w * float(int(colour[3 * s_i + c]) - int(low[3 * s_i + c]));
                    weight2[t_i] += w * w;
                }
            }
        }

    for (std::size_t i = 0; i < texels; ++i) {
        const float t = trust[i];
        if (!raster.covers(i) || t >= 1.0f || weight2[i] <= 1e-6f)
            continue;
        const float scale = 1.0f / std::sqrt(weight2[i]);
        std::uint8_t* out = color.pixels.data() + 3 * i;
        for (int c = 0; c < 3; ++c) {
            const float made = float(low[3 * i + c]) + detail[3 * i + c] * scale;
            const float mixed = t * float(out[c]) + (1 - t) * made;
            out[c] = static_cast<std::uint8_t>(std::clamp(mixed + 0.5f, 0.0f, 255.0f));
        }
    }
}

}  // namespace facetween::texture::detail
