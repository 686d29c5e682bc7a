#include "facetween/texture/fuse.hpp"

#include <algorithm>
#include <cmath>
#include <exception>
#include <numeric>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/cv_image.hpp"
#include "skin_detail.hpp"

namespace facetween::texture {
namespace {

struct Filled {
    Image color;
    double coverage = 0;
    double inpainted = 0;
};

/// Bilinear sample of premultiplied colour and weight at texel-centre coordinates (x, y).
void sample_weighted(const std::vector<float>& premultiplied, const std::vector<float>& weight,
                     int size, float x, float y, float rgb[3], float& w) {
    x = std::clamp(x, 0.0f, size - 1.0f);
    y = std::clamp(y, 0.0f, size - 1.0f);
    const int x0 = std::min(static_cast<int>(x), size - 2),
              y0 = std::min(static_cast<int>(y), size - 2);
    const float fx = x - x0, fy = y - y0;
    const float k[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
    const std::size_t i[4] = {static_cast<std::size_t>(y0) * size + x0,
                              static_cast<std::size_t>(y0) * size + x0 + 1,
                              static_cast<std::size_t>(y0 + 1) * size + x0,
                              static_cast<std::size_t>(y0 + 1) * size + x0 + 1};
    w = 0;
    rgb[0] = rgb[1] = rgb[2] = 0;
    for (int n = 0; n < 4; ++n) {
        w += k[n] * weight[i[n]];
        for (int c = 0; c < 3; ++c)
            rgb[c] += k[n] * premultiplied[3 * i[n] + c];
    }
}

/// The weights of this photo's and the other photo's sample at one texel (see FuseOptions).
inline std::pair<float, float> photo_weights(float own, float other, float inv_full) {
    const float w_own = std::min(1.0f, own * inv_full);
    return {w_own, (1.0f - w_own) * std::min(1.0f, other * inv_full)};
}

inline std::uint8_t to_byte(float v) {
    return static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f));
}

/// Weight with which a face texel keeps its own (photo or mirrored) colour in the hole filling:
/// 1 from inpaint_below up, ramping smoothly to 0 below (so that filled regions blend into seen
/// ones without a seam); 0 outside the face.
inline float keep_weight(float w, bool face, float inpaint_below) {
    if (!face)
        return 0.0f;
    if (inpaint_below <= 0 || w >= inpaint_below)
        return 1.0f;
    const float s = std::max(0.0f, w / inpaint_below);
    return s * s * (3.0f - 2.0f * s);
}

/// One level of the pull-push pyramid: premultiplied RGB and weight per texel, n x n.
struct Level {
    int n = 0;
    std::vector<float> rgbw;  // n * n * 4
};

/// Pull: each coarse texel sums its (up to) 2 x 2 children; the sum of weights is clipped to 1
/// and the colour renormalised, so a coarse texel with any fully known child is fully known.
void pull(const Level& fine, Level& coarse) {
    coarse.n = (fine.n + 1) / 2;
    coarse.rgbw.assign(static_cast<std::size_t>(coarse.n) * coarse.n * 4, 0.0f);
    for (int y = 0; y < coarse.n; ++y)
        for (int x = 0; x < coarse.n; ++x) {
            float sum[4] = {0, 0, 0, 0};
            for (int dy = 0; dy < 2; ++dy)
                for (int dx = 0; dx < 2; ++dx) {
                    const int fx = 2 * x + dx, fy = 2 * y + dy;
                    if (fx >= fine.n || fy >= fine.n)
                        continue;
                    const float* c =
                        fine.rgbw.data() + 4 * (static_cast<std::size_t>(fy) * fine.n + fx);
                    for (int k = 0; k < 4; ++k)
                        sum[k] += c[k];
                }
            float* out = coarse.rgbw.data() + 4 * (static_cast<std::size_t>(y) * coarse.n + x);
            if (sum[3] > 1.0f) {
                const float scale = 1.0f / sum[3];
                for (int k = 0; k < 4; ++k)
                    out[k] = sum[k] * scale;
            } else {
                std::copy_n(sum, 4, out);
            }
        }
}

/// The colour of a complete `level` (weight 1 everywhere) at texel (x, y) of a raster 2^octaves
/// times its size, bilinearly (texel centres: x maps to (x + 0.5) / 2^octaves - 0.5).
inline void sample_level(const Level& level, int octaves, int x, int y, float rgb[3]) {
    const float scale = 1.0f / static_cast<float>(1 << octaves);
    const float cx = std::clamp((x + 0.5f) * scale - 0.5f, 0.0f, level.n - 1.0f);
    const float cy = std::clamp((y + 0.5f) * scale - 0.5f, 0.0f, level.n - 1.0f);
    const int x0 = std::min(static_cast<int>(cx), std::max(0, level.n - 2));
    const int y0 = std::min(static_cast<int>(cy), std::max(0, level.n - 2));
    const int x1 = std::min(x0 + 1, level.n - 1), y1 = std::min(y0 + 1, level.n - 1);
    const float fx = cx - x0, fy = cy - y0;
    const float k[4] = {(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy};
    const std::size_t at[4] = {
        static_cast<std::size_t>(y0) * level.n + x0, static_cast<std::size_t>(y0) * level.n + x1,
        static_cast<std::size_t>(y1) * level.n + x0, static_cast<std::size_t>(y1) * level.n + x1};
    rgb[0] = rgb[1] = rgb[2] = 0;
    for (int n = 0; n < 4; ++n)
        for (int c = 0; c < 3; ++c)
            rgb[c] += k[n] * level.rgbw[4 * at[n] + c];
}

/// The colour of `coarse` (complete) at fine texel (x, y) of a level twice its size.
inline void upsample(const Level& coarse, int x, int y, float rgb[3]) {
    sample_level(coarse, 1, x, y, rgb);
}

/// Push: completes `fine` from the complete coarser level: colour = w c + (1 - w) up(coarse).
void push(const Level& coarse, Level& fine) {
    for (int y = 0; y < fine.n; ++y)
        for (int x = 0; x < fine.n; ++x) {
            float* c = fine.rgbw.data() + 4 * (static_cast<std::size_t>(y) * fine.n + x);
            const float w = std::min(1.0f, c[3]);
            if (w >= 1.0f) {
                const float scale = 1.0f / c[3];
                for (int k = 0; k < 3; ++k)
                    c[k] *= scale;
            } else {
                float up[3];
                upsample(coarse, x, y, up);
                for (int k = 0; k < 3; ++k)
                    c[k] = c[k] + (1.0f - w) * up[k];
            }
            c[3] = 1.0f;
        }
}

/// The pyramid of a pull-push fill of `colour` (size x size RGB) with per-texel weights `keep`
/// in [0, 1]: levels[0] is the complete half-size level, from which a texel's fill is
/// upsample(levels[0], x, y).
std::vector<Level> pull_push_pyramid(const std::vector<float>& colour,
                                     const std::vector<float>& keep, int size) {
    // Level 0 stays implicit (colour + keep weight); level 1 is pulled from it directly.
    std::vector<Level> levels(1);
    Level& first = levels[0];
    first.n = (size + 1) / 2;
    first.rgbw.assign(static_cast<std::size_t>(first.n) * first.n * 4, 0.0f);
    for (int y = 0; y < size; ++y) {
        float* row = first.rgbw.data() + 4 * static_cast<std::size_t>(y / 2) * first.n;
        for (int x = 0; x < size; ++x) {
            const std::size_t i = static_cast<std::size_t>(y) * size + x;
            const float w = keep[i];
            if (w <= 0)
                continue;
            float* c = row + 4 * (x / 2);
            for (int k = 0; k < 3; ++k)
                c[k] += w * colour[3 * i + k];
            c[3] += w;
        }
    }
    for (std::size_t i = 0; i < first.rgbw.size(); i += 4)
        if (first.rgbw[i + 3] > 1.0f) {
            const float scale = 1.0f / first.rgbw[i + 3];
            for (int k = 0; k < 4; ++k)
                first.rgbw[i + k] *= scale;
        }
    while (levels.back().n > 1) {
        Level coarse;
        pull(levels.back(), coarse);
        levels.push_back(std::move(coarse));
    }
    // The 1 x 1 level is the weighted mean of all known colours: complete it, then push up.
    {
        float* c = levels.back().rgbw.data();
        if (c[3] > 0)
            for (int k = 0; k < 3; ++k)
                c[k] /= c[3];
        c[3] = 1.0f;
    }
    for (std::size_t l = levels.size() - 1; l-- > 0;)
        push(levels[l + 1], levels[l]);
    return levels;
}

/// Hole filling by a pull-push pyramid (Gortler et al., The Lumigraph, 1996): the known colours
/// are averaged down to 1 x 1, then every level fills what it does not know from the bilinear
/// upsampling of the level below. Known face texels keep their colour; weak ones blend into the
/// fill; the result is smooth across hole borders. Linear in the texel count.
Image pull_push_fill(const std::vector<float>& colour, const std::vector<float>& weight,
                     const UvRaster& raster, const FuseOptions& options) {
    const int size = raster.size;
    const std::size_t texels = static_cast<std::size_t>(size) * size;
    std::vector<float> keep(texels);
    for (std::size_t i = 0; i < texels; ++i)
        keep[i] = keep_weight(weight[i], raster.triangle[i] >= 0, options.inpaint_below);
    const std::vector<Level> levels = pull_push_pyramid(colour, keep, size);

    Image result(size, size, 3, 0);
    cv::parallel_for_(cv::Range(0, size), [&](const cv::Range& rows) {
        for (int y = rows.start; y < rows.end; ++y)
            for (int x = 0; x < size; ++x) {
                const std::size_t i = static_cast<std::size_t>(y) * size + x;
                const float w = keep[i];
                float rgb[3] = {colour[3 * i], colour[3 * i + 1], colour[3 * i + 2]};
                if (w < 1.0f) {
                    float up[3];
                    upsample(levels[0], x, y, up);
                    for (int k = 0; k < 3; ++k)
                        rgb[k] = w * rgb[k] + (1.0f - w) * up[k];
                }
                std::uint8_t* out = result.pixels.data() + 3 * i;
                for (int k = 0; k < 3; ++k)
                    out[k] = to_byte(rgb[k]);
            }
    });
    return result;
}

/// The former hole filling: nearest valid colour everywhere (distance transform with labels),
/// then OpenCV's Telea inpainting of the face's holes. Kept as an option (HoleFill::telea).
Image telea_fill(const std::vector<float>& mirrored, const std::vector<float>& weight2,
                 const UvRaster& raster, const FuseOptions& options) {
    const int size = raster.size;
    const std::size_t texels = static_cast<std::size_t>(size) * size;
    cv::Mat invalid(size, size, CV_8U);
    std::int64_t holes = 0;
    for (std::size_t i = 0; i < texels; ++i) {
        const bool valid = raster.triangle[i] >= 0 && weight2[i] >= options.inpaint_below;
        invalid.data[i] = valid ? 0 : 255;  // distanceTransform measures to the zeros
        holes += raster.triangle[i] >= 0 && !valid;
    }
    const std::int64_t valid_count =
        std::count_if(invalid.data, invalid.data + texels, [](std::uint8_t v) { return v == 0; });
    cv::Mat distance, labels;
    cv::distanceTransform(invalid, distance, labels, cv::DIST_L2, cv::DIST_MASK_3,
                          cv::DIST_LABEL_PIXEL);
    std::vector<std::int32_t> texel_of_label(static_cast<std::size_t>(valid_count) + 1, 0);
    for (std::size_t i = 0; i < texels; ++i)
        if (invalid.data[i] == 0) {
            const std::int32_t label = labels.ptr<std::int32_t>()[i];
            if (label >= 0 && static_cast<std::size_t>(label) < texel_of_label.size())
                texel_of_label[static_cast<std::size_t>(label)] = static_cast<std::int32_t>(i);
        }
    Image result(size, size, 3, 0);
    for (std::size_t i = 0; i < texels; ++i) {
        const std::size_t from =
            invalid.data[i] == 0
                ? i
                : static_cast<std::size_t>(texel_of_label[static_cast<std::size_t>(
                      std::clamp<std::int32_t>(labels.ptr<std::int32_t>()[i], 0,
                                               static_cast<std::int32_t>(valid_count)))]);
        for (int c = 0; c < 3; ++c)
            result.pixels[3 * i + c] = to_byte(mirrored[3 * from + c]);
    }
    if (holes > 0) {
        cv::Mat mask(size, size, CV_8U, cv::Scalar(0));
        for (std::size_t i = 0; i < texels; ++i)
            mask.data[i] = raster.triangle[i] >= 0 && invalid.data[i] != 0 ? 255 : 0;
        const int radius = std::max(1, options.inpaint_radius * size / 1024);
        cv::Rect box = cv::boundingRect(mask);
        box.x -= 2 * radius;
        box.y -= 2 * radius;
        box.width += 4 * radius;
        box.height += 4 * radius;
        box &= cv::Rect(0, 0, size, size);
        cv::Mat color = io::mat_view(result);
        cv::Mat patch;
        cv::inpaint(color(box), mask(box), patch, radius, cv::INPAINT_TELEA);
        patch.copyTo(color(box), mask(box));
    }
    return result;
}

/// Seamless blending of a second source of colour into a first (the other photo into this one,
/// the mirrored side into the photos'): a membrane, the smooth part of Poisson cloning (Farbman
/// et al. 2009). `difference(i, d)` gives the first's colour less the second's at face texel i
/// where both are well seen (false elsewhere); differences of more than 48 grey levels (an
/// expression's, not the light's) do not count. They are filled smoothly over the whole texture
/// by the pull-push pyramid and read at its 1/16 scale (16 texels at 1024). Added to the second
/// source, the offset makes it agree with the first where the two meet, so there is no seam
/// where one takes over. Empty when fewer than 1000 texels give a difference.
struct Membrane {
    Level smooth;     ///< complete; empty (n = 0) for no offset
    int octaves = 0;  ///< one of its texels spans 2^octaves texels of the raster
    /// The offset at texel (x, y) of the raster (0 when empty).
    void at(int x, int y, float rgb[3]) const {
        if (smooth.n == 0) {
            rgb[0] = rgb[1] = rgb[2] = 0;
            return;
        }
        sample_level(smooth, octaves, x, y, rgb);
    }
};

template <typename Difference>
Membrane membrane(const UvRaster& raster, Difference&& difference) {
    // The differences on a grid of one texel in `stride` each way (256 x 256 at any size from
    // 256 up): the membrane is smooth at 16 x that scale, so one sample per cell is plenty.
    const int size = raster.size, stride = std::max(1, size / 256);
    const int n = (size + stride - 1) / stride;
    const std::size_t cells = static_cast<std::size_t>(n) * n;
    std::vector<float> differences(cells * 3, 0.0f), keep(cells, 0.0f);
    std::size_t shared = 0;
    for (int cy = 0; cy < n; ++cy)
        for (int cx = 0; cx < n; ++cx) {
            const int x = std::min(size - 1, cx * stride + stride / 2),
                      y = std::min(size - 1, cy * stride + stride / 2);
            const std::size_t i = static_cast<std::size_t>(y) * size + x;
            float d[3];
            if (raster.triangle[i] < 0 || !difference(i, d) ||
                std::max({std::abs(d[0]), std::abs(d[1]), std::abs(d[2])}) > 48.0f)
                continue;
            const std::size_t c = static_cast<std::size_t>(cy) * n + cx;
            std::copy_n(d, 3, &differences[3 * c]);
            keep[c] = 1.0f;
            ++shared;
        }
    if (shared * stride * stride < 1000)
        return {};
    std::vector<Level> levels = pull_push_pyramid(differences, keep, n);
    // The level whose texel spans 16 texels at 1024 (size / 64): 2^octaves texels of the raster.
    const int octaves = std::max(1, static_cast<int>(std::lround(std::log2(size / 64.0))));
    const int strides = static_cast<int>(std::lround(std::log2(stride)));
    const int index = std::clamp(octaves - strides - 1, 0, static_cast<int>(levels.size()) - 1);
    Membrane m;
    m.smooth = std::move(levels[static_cast<std::size_t>(index)]);
    m.octaves = index + 1 + strides;
    return m;
}

/// The photo samples of one texture: premultiplied RGB and weight per texel.
struct PhotoSamples {
    std::vector<float> premultiplied;  // texels * 3
    std::vector<float> weight;         // texels, in [0, 1]
};

/// This photo's sample at each face texel, then the other photo's where this one is weak or
/// blind; then the weakly seen samples (near the silhouette, at grazing angles) that disagree
/// with the colour the fully seen texels around them predict lose their weight: there a photo
/// shows the backdrop, hair or an ear where the model has cheek, and the mirror would copy it to
/// the other side too.
PhotoSamples photo_samples(const ExtractedTexture& own, const ExtractedTexture& other,
                           const UvRaster& raster, const FuseOptions& options) {
    const std::size_t texels = static_cast<std::size_t>(raster.size) * raster.size;
    const float inv_full = 1.0f / options.full_confidence;
    PhotoSamples s;
    s.premultiplied.assign(texels * 3, 0.0f);
    s.weight.assign(texels, 0.0f);
    Membrane offset;
    if (options.seamless)
        offset = membrane(raster, [&](std::size_t i, float d[3]) {
            if (own.confidence[i] < 0.5f || other.confidence[i] < 0.5f)
                return false;
            for (int c = 0; c < 3; ++c)
                d[c] = float(own.color.pixels[3 * i + c]) - float(other.color.pixels[3 * i + c]);
            return true;
        });
    bool weak = false;
    for (std::size_t i = 0; i < texels; ++i) {
        if (raster.triangle[i] < 0)
            continue;
        const auto [w_own, w_other] =
            photo_weights(own.confidence[i], other.confidence[i], inv_full);
        const float w = w_own + w_other;
        if (w <= 0)
            continue;
        const std::uint8_t* a = own.color.pixels.data() + 3 * i;
        const std::uint8_t* b = other.color.pixels.data() + 3 * i;
        float shift[3] = {0, 0, 0};
        if (w_other > 0)
            offset.at(int(i % std::size_t(raster.size)), int(i / std::size_t(raster.size)), shift);
        for (int c = 0; c < 3; ++c)
            s.premultiplied[3 * i + c] =
                w_own * a[c] + w_other * std::clamp(b[c] + shift[c], 0.0f, 255.0f);
        s.weight[i] = w;
        weak = weak || w < 1.0f;
    }
    if (options.outlier_difference <= 0 || !weak)
        return s;
    // The prediction: a pull-push fill from the fully seen texels alone (weight 1, so their
    // premultiplied colour is their colour; the pyramid reads colours only where `sure` is set).
    std::vector<float> sure(texels, 0.0f);
    bool any_sure = false;
    for (std::size_t i = 0; i < texels; ++i)
        if (s.weight[i] >= 1.0f) {
            sure[i] = 1.0f;
            any_sure = true;
        }
    if (!any_sure)
        return s;
    const std::vector<Level> predicted = pull_push_pyramid(s.premultiplied, sure, raster.size);
    // Full weight up to half the allowed difference, none from the difference up.
    const float keep_up_to = 0.5f * options.outlier_difference;
    const float inv_ramp = 1.0f / (options.outlier_difference - keep_up_to);
    for (std::size_t i = 0; i < texels; ++i) {
        const float w = s.weight[i];
        if (w <= 0 || w >= 1.0f)
            continue;
        float expected[3];
        upsample(predicted[0], int(i % std::size_t(raster.size)), int(i / std::size_t(raster.size)),
                 expected);
        float difference = 0;
        for (int c = 0; c < 3; ++c)
            difference =
                std::max(difference, std::abs(s.premultiplied[3 * i + c] / w - expected[c]));
        const float t = std::clamp((difference - keep_up_to) * inv_ramp, 0.0f, 1.0f);
        const float keep = 1.0f - t * t * (3.0f - 2.0f * t);
        s.weight[i] = w * keep;
        for (int c = 0; c < 3; ++c)
            s.premultiplied[3 * i + c] *= keep;
    }
    return s;
}

Filled fill_one(const ExtractedTexture& own, const ExtractedTexture& other, const UvRaster& raster,
                const std::vector<int>& symmetry, const Mesh& mesh, const FuseOptions& options) {
    const int size = raster.size;
    const std::size_t texels = static_cast<std::size_t>(size) * size;

    // 1. The photos' samples.
    PhotoSamples samples = photo_samples(own, other, raster, options);
    std::vector<float>& premultiplied = samples.premultiplied;
    const std::vector<float>& weight = samples.weight;
    double photo_weight = 0;
    for (float w : weight)
        photo_weight += w;

    // How much of each texel's detail a photo really saw: none at grazing angles (confidence
    // 0.3 and below: stretched samples, streaks), all from 0.6 up.
    std::vector<float> seen(texels, 0.0f);
    for (std::size_t i = 0; i < texels; ++i) {
        const float c = std::clamp((std::max(own.confidence[i], other.confidence[i]) - 0.3f) / 0.3f,
                                   0.0f, 1.0f);
        seen[i] = c * c * (3 - 2 * c);
    }
    // ... and with the mirror's share of what it saw (below).
    std::vector<float> trust = seen;

    // 2. The left/right mirrored texel for what neither photo saw well: its sample (colour and
    //    weight) at every face texel, shifted seamlessly to the photos' colour where both are
    //    known, then blended in where the photos are weak. mirror_sample: the colour and weight
    //    at face texel i, and the mirrored texel.
    const auto mirror_sample = [&](std::size_t i, float rgb[3], float& w) {
        const std::int32_t f = raster.triangle[i];
        Eigen::Vector2f uv = Eigen::Vector2f::Zero();
        for (int k = 0; k < 3; ++k)
            uv += raster.bary[3 * i + k] * mesh.uvs.row(symmetry[mesh.triangles(f, k)]).transpose();
        sample_weighted(premultiplied, weight, size, uv.x() * size - 0.5f, uv.y() * size - 0.5f,
                        rgb, w);
        if (w > 1e-4f)
            for (int c = 0; c < 3; ++c)
                rgb[c] /= w;
        else
            w = 0;
        const int mx = std::clamp(static_cast<int>(uv.x() * size), 0, size - 1),
                  my = std::clamp(static_cast<int>(uv.y() * size), 0, size - 1);
        return static_cast<std::size_t>(my) * size + mx;
    };
    Membrane mirror_offset;
    if (options.seamless)
        mirror_offset = membrane(raster, [&](std::size_t i, float d[3]) {
            if (weight[i] < 1.0f)
                return false;
            float m_rgb[3], m_w;
            mirror_sample(i, m_rgb, m_w);
            if (m_w < 1.0f)
                return false;
            for (int c = 0; c < 3; ++c)
                d[c] = premultiplied[3 * i + c] / weight[i] - m_rgb[c];
            return true;
        });
    std::vector<float> mirrored(texels * 3, 0.0f), weight2(texels, 0.0f);
    for (std::size_t i = 0; i < texels; ++i) {
        if (raster.triangle[i] < 0)
            continue;
        const float w1 = weight[i];
        float rgb[3] = {premultiplied[3 * i], premultiplied[3 * i + 1], premultiplied[3 * i + 2]};
        float w = w1;
        if (w1 < 1.0f) {
            float m_rgb[3], m_w;
            const std::size_t j = mirror_sample(i, m_rgb, m_w);
            if (m_w > 0) {
                const float share = (1.0f - w1) * std::min(1.0f, m_w);
                float shift[3];
                mirror_offset.at(int(i % std::size_t(size)), int(i / std::size_t(size)), shift);
                for (int c = 0; c < 3; ++c)
                    rgb[c] += share * std::clamp(m_rgb[c] + shift[c], 0.0f, 255.0f);
                w += share;
                trust[i] = std::min(1.0f, trust[i] + share * seen[j]);
            }
        }
        if (w > 0)
            for (int c = 0; c < 3; ++c)
                mirrored[3 * i + c] = rgb[c] / w;
        weight2[i] = w;
    }

    // The photos' samples and what they saw have served: let them go before the fill's and
    // the skin detail's buffers are made (16 + 4 MB at 1024 x 1024).
    samples = {};
    seen = {};

    // 3. Holes: face texels whose photo + mirror weight stays below inpaint_below, and (for
    //    texture filtering at the UV border) everything outside the face.
    std::int64_t holes = 0, valid_count = 0;
    for (std::size_t i = 0; i < texels; ++i) {
        const bool face = raster.triangle[i] >= 0;
        const bool valid = face && weight2[i] >= options.inpaint_below;
        holes += face && !valid;
        valid_count += valid;
    }
    if (valid_count == 0)
        fail(ErrorKind::input,
             "texture fusion: neither photo nor its mirror gives any texel of the face");
    Filled result;
    if (options.hole_fill == HoleFill::pull_push)
        result.color = pull_push_fill(mirrored, weight2, raster, options);
    else
        result.color = telea_fill(mirrored, weight2, raster, options);
    mirrored = {};
    weight2 = {};
    // 4. Skin detail where no photo saw any: from the skin they did see, the same in both
    //    textures' places (one seed), so the morph does not cross-fade two patterns.
    if (options.skin_detail)
        detail::synthesise_skin_detail(result.color, trust, raster, 0x5eedu);
    if (!options.fill_outside)
        for (std::size_t i = 0; i < texels; ++i)
            if (raster.triangle[i] < 0)
                std::fill_n(result.color.pixels.data() + 3 * i, 3, std::uint8_t(0));
    const double face = static_cast<double>(std::max<std::int64_t>(1, raster.face_texels));
    result.coverage = photo_weight / face;
    result.inpainted = static_cast<double>(holes) / face;
    return result;
}

void check_texture(const ExtractedTexture& t, int size, const char* which) {
    const std::size_t texels = static_cast<std::size_t>(size) * size;
    if (t.color.width != size || t.color.height != size || t.color.channels != 3 ||
        t.color.pixels.size() != texels * 3 || t.confidence.size() != texels)
        fail(ErrorKind::usage,
             "texture fusion: texture {} is {} x {} x {} with {} confidences, expected {} x {} RGB",
             which, t.color.width, t.color.height, t.color.channels, t.confidence.size(), size,
             size);
}

}  // namespace

std::vector<int> build_symmetry_map(const Mesh& mean_shape) {
    const Eigen::Index n = mean_shape.vertices.rows();
    if (n == 0)
        fail(ErrorKind::model, "symmetry map: the mesh has no vertices");
    if (!mean_shape.vertices.allFinite())
        fail(ErrorKind::model, "symmetry map: a vertex is not finite");
    const float centre = mean_shape.vertices.col(0).mean();
    std::vector<int> order(static_cast<std::size_t>(n));
    std::iota(order.begin(), order.end(), 0);
    std::sort(order.begin(), order.end(),
              [&](int i, int j) { return mean_shape.vertices(i, 0) < mean_shape.vertices(j, 0); });
    std::vector<float> xs(order.size());
    for (std::size_t k = 0; k < order.size(); ++k)
        xs[k] = mean_shape.vertices(order[k], 0);

    std::vector<int> mirror(static_cast<std::size_t>(n));
    for (Eigen::Index i = 0; i < n; ++i) {
        const Eigen::Vector3f q(2 * centre - mean_shape.vertices(i, 0), mean_shape.vertices(i, 1),
                                mean_shape.vertices(i, 2));
        // Walk outwards from q.x along the x-sorted vertices while |dx| can still beat the best.
        const std::size_t start =
            static_cast<std::size_t>(std::lower_bound(xs.begin(), xs.end(), q.x()) - xs.begin());
        float best = std::numeric_limits<float>::infinity();
        int best_vertex = static_cast<int>(i);
        for (std::size_t k = start; k < xs.size() && (xs[k] - q.x()) * (xs[k] - q.x()) < best;
             ++k) {
            const float d = (mean_shape.vertices.row(order[k]).transpose() - q).squaredNorm();
            if (d < best)
                best = d, best_vertex = order[k];
        }
        for (std::size_t k = start; k-- > 0 && (q.x() - xs[k]) * (q.x() - xs[k]) < best;) {
            const float d = (mean_shape.vertices.row(order[k]).transpose() - q).squaredNorm();
            if (d < best)
                best = d, best_vertex = order[k];
        }
        mirror[static_cast<std::size_t>(i)] = best_vertex;
    }
    return mirror;
}

std::vector<float> photo_weight(const ExtractedTexture& own, const ExtractedTexture& other,
                                const UvRaster& raster, const FuseOptions& options) {
    options.validate();
    check_texture(own, raster.size, "own");
    check_texture(other, raster.size, "other");
    return photo_samples(own, other, raster, options).weight;
}

void FuseOptions::validate() const {
    if (!(full_confidence > 0 && full_confidence <= 1))
        fail(ErrorKind::usage, "texture fusion: full_confidence {} is outside (0, 1]",
             full_confidence);
    if (!(inpaint_below >= 0 && inpaint_below <= 1))
        fail(ErrorKind::usage, "texture fusion: inpaint_below {} is outside [0, 1]", inpaint_below);
    if (!(outlier_difference >= 0 && outlier_difference <= 255))
        fail(ErrorKind::usage, "texture fusion: outlier_difference {} is outside [0, 255]",
             outlier_difference);
    if (inpaint_radius < 1 || inpaint_radius > 32)
        fail(ErrorKind::usage, "texture fusion: inpaint_radius {} is outside 1..32",
             inpaint_radius);
}

FusedTextures fuse_textures(const ExtractedTexture& a, const ExtractedTexture& b,
                            const UvRaster& raster, const std::vector<int>& symmetry,
                            const Mesh& mesh, const FuseOptions& options) {
    options.validate();
    check_texture(a, raster.size, "a");
    check_texture(b, raster.size, "b");
    const Eigen::Index n = mesh.vertices.rows();
    if (mesh.triangles.rows() != raster.triangle_count || n != raster.vertex_count ||
        mesh.uvs.rows() != n)
        fail(ErrorKind::usage,
             "texture fusion: the mesh ({} vertices, {} triangles) is not the one of the UV raster",
             n, mesh.triangles.rows());
    if (static_cast<Eigen::Index>(symmetry.size()) != n)
        fail(ErrorKind::usage, "texture fusion: the symmetry map has {} entries for {} vertices",
             symmetry.size(), n);
    for (int s : symmetry)
        if (s < 0 || s >= n)
            fail(ErrorKind::usage, "texture fusion: the symmetry map refers to vertex {}", s);

    FusedTextures result;
    // The two textures are independent: one per core (exceptions carried out of the workers).
    Filled filled[2];
    std::exception_ptr error[2];
    cv::parallel_for_(cv::Range(0, 2), [&](const cv::Range& range) {
        for (int k = range.start; k < range.end; ++k) {
            try {
                filled[k] = k == 0 ? fill_one(a, b, raster, symmetry, mesh, options)
                                   : fill_one(b, a, raster, symmetry, mesh, options);
            } catch (...) {
                error[k] = std::current_exception();
            }
        }
    });
    for (const std::exception_ptr& e : error)
        if (e)
            std::rethrow_exception(e);
    Filled& fa = filled[0];
    Filled& fb = filled[1];
    result.a = std::move(fa.color);
    result.b = std::move(fb.color);
    result.coverage_a = fa.coverage;
    result.coverage_b = fb.coverage;
    result.inpainted_a = fa.inpainted;
    result.inpainted_b = fb.inpainted;
    return result;
}

}  // namespace facetween::texture
