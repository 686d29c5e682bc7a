#include "facetween/morph/warp.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#if defined(__SSE2__)
#include <emmintrin.h>
#include <xmmintrin.h>
#endif
#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#include <immintrin.h>
#define FACETWEEN_WARP_AVX2 1  // an AVX2 span kernel, chosen at run time where the CPU has it
#endif

#include <Eigen/LU>
#include <opencv2/core.hpp>

#include "facetween/core/error.hpp"
#include "facetween/core/rgbx.hpp"

namespace facetween::morph {
namespace {

constexpr int band_rows = 32;
constexpr int prefetch_rows = 4;  // how far ahead render_band prefetches source rows

/// Bilinear sample at 16.16 fixed-point (x, y) in the framed buffer (see padded_rgbx), x and y
/// in [0, (width + 1) << 16) x [0, (height + 1) << 16).
inline std::uint32_t sample(const std::uint32_t* texels, int stride, int x, int y) {
    const std::uint32_t* p = texels + static_cast<std::ptrdiff_t>(y >> 16) * stride + (x >> 16);
    const std::uint32_t fx = static_cast<std::uint32_t>((x >> 8) & 0xFF);
    const std::uint32_t fy = static_cast<std::uint32_t>((y >> 8) & 0xFF);
    const std::uint32_t top = lerp_rgbx(p[0], p[1], fx);
    const std::uint32_t bottom = lerp_rgbx(p[stride], p[stride + 1], fx);
    return lerp_rgbx(top, bottom, fy);
}

/// RGBX copy with a one-texel replicated frame on every side: texel (x, y) is at
/// guard + (y + 1) * (width + 2) + x + 1, so bilinear samples anywhere in [-1, width] x
/// [-1, height] are valid without clamping.
inline bool in_range(int v, int max) {
    return v >= 0 && v <= max;
}

inline void store(std::uint8_t* dst, std::uint32_t c) {
    dst[0] = static_cast<std::uint8_t>(c);
    dst[1] = static_cast<std::uint8_t>(c >> 8);
    dst[2] = static_cast<std::uint8_t>(c >> 16);
}

/// Texels kept before and after the framed buffer (copies of its first and last texel), so that
/// the AVX2 kernel may load 16 bytes from 2 texels before to 3 texels after any sample's texel.
constexpr std::size_t guard = 4;

std::vector<std::uint32_t> padded_rgbx(const Image& image) {
    const int stride = image.width + 2;
    std::vector<std::uint32_t> texels(static_cast<std::size_t>(stride) * (image.height + 2) +
                                      2 * guard);
    for (int y = -1; y <= image.height; ++y) {
        const std::uint8_t* row = image.at(0, std::clamp(y, 0, image.height - 1));
        std::uint32_t* dst = texels.data() + guard + static_cast<std::size_t>(y + 1) * stride;
        for (int x = 0; x < image.width; ++x)
            dst[x + 1] = std::uint32_t(row[3 * x]) | (std::uint32_t(row[3 * x + 1]) << 8) |
                         (std::uint32_t(row[3 * x + 2]) << 16);
        dst[0] = dst[1];
        dst[image.width + 1] = dst[image.width];
    }
    std::fill_n(texels.begin(), guard, texels[guard]);
    std::fill_n(texels.end() - guard, guard, texels[texels.size() - guard - 1]);
    return texels;
}

/// x where the edge from `top` to `bottom` (top.y < bottom.y) crosses the line at height y.
/// Both triangles sharing an edge see its end points in the same order, so they compute the same
/// x: the scan conversion below is watertight.
inline float edge_x(const Eigen::Vector2f& top, const Eigen::Vector2f& bottom, float y) {
    return top.x() + (y - top.y()) * (bottom.x() - top.x()) / (bottom.y() - top.y());
}

inline bool before(const Eigen::Vector2f& p, const Eigen::Vector2f& q) {
    return p.y() < q.y() || (p.y() == q.y() && p.x() < q.x());
}

/// One run of output pixels inside one triangle: where its first pixel samples a and b (16.16
/// fixed point in the framed buffers) and how far each coordinate moves per pixel.
struct Span {
    int ax, ay, bx, by;  // 16.16 fixed point, frame-shifted
    int step_ax, step_ay, step_bx, step_by;
};

/// Writes `count` pixels of a span (RGB, from `dst` on): a and b sampled bilinearly, blended
/// with weight `blend` in [0, 256]; advances `s`. Every sample coordinate must lie in
/// [0, (width + 1) << 16) x [0, (height + 1) << 16). Writes nothing past the last pixel.
inline void span_scalar(const std::uint32_t* a, const std::uint32_t* b, int stride, Span& s,
                        std::uint32_t blend, std::uint8_t* dst, int count) {
    for (int k = 0; k < count; ++k, dst += 3) {
        store(dst, lerp_rgbx(sample(a, stride, s.ax, s.ay), sample(b, stride, s.bx, s.by), blend));
        s.ax += s.step_ax;
        s.ay += s.step_ay;
        s.bx += s.step_bx;
        s.by += s.step_by;
    }
}

#if defined(__SSE2__)
/// Per 128-bit lane [left, right, left', right'] texels of pixels (0, 1) and (2, 3) at texel
/// offsets o[0..3] from `base`: 16-byte loads, the second pixel's from 2 texels before its own.
__attribute__((target("avx2"), always_inline)) inline __m256i pair_rows(const std::uint32_t* base,
                                                                        const std::int32_t o[4]) {
    const __m256i first = _mm256_inserti128_si256(
        _mm256_castsi128_si256(_mm_loadu_si128(reinterpret_cast<const __m128i*>(base + o[0]))),
        _mm_loadu_si128(reinterpret_cast<const __m128i*>(base + o[2])), 1);
    const __m256i second = _mm256_inserti128_si256(
        _mm256_castsi128_si256(_mm_loadu_si128(reinterpret_cast<const __m128i*>(base + o[1] - 2))),
        _mm_loadu_si128(reinterpret_cast<const __m128i*>(base + o[3] - 2)), 1);
    return _mm256_blend_epi32(first, second, 0b11001100);
}

/// Bilinear samples of 4 consecutive span pixels in one image: X, Y hold the 16.16 coordinates
/// of the 4 pixels. Returns two registers of 16-bit channels (pixels 0-1 and 2-3, RGBX each).
inline void sample4_sse2(const std::uint32_t* texels, int stride, __m128i X, __m128i Y,
                         __m128i row_weight, __m128i& c01, __m128i& c23) {
    const __m128i zero = _mm_setzero_si128();
    const __m128i low16 = _mm_set1_epi32(0xFFFF);
    const __m128i frac_mask = _mm_set1_epi32(0xFF);
    const __m128i full = _mm_set1_epi16(256);
    const __m128i half = _mm_set1_epi16(128);
    // Texel offsets y * stride + x through one 16-bit multiply-add per lane.
    const __m128i xy = _mm_or_si128(_mm_and_si128(_mm_srai_epi32(X, 16), low16),
                                    _mm_slli_epi32(_mm_srai_epi32(Y, 16), 16));
    alignas(16) std::int32_t offset[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(offset), _mm_madd_epi16(xy, row_weight));
    // Fractions (8 bits) broadcast per pixel: [fx0 x4, fx1 x4] and so on.
    const __m128i f = _mm_packs_epi32(_mm_and_si128(_mm_srli_epi32(X, 8), frac_mask),
                                      _mm_and_si128(_mm_srli_epi32(Y, 8), frac_mask));
    const __m128i fx = _mm_unpacklo_epi16(f, f), fy = _mm_unpackhi_epi16(f, f);
    const __m128i wx[2] = {_mm_unpacklo_epi32(fx, fx), _mm_unpackhi_epi32(fx, fx)};
    const __m128i wy[2] = {_mm_unpacklo_epi32(fy, fy), _mm_unpackhi_epi32(fy, fy)};
    __m128i result[2];
    for (int pair = 0; pair < 2; ++pair) {
        const std::uint32_t* p0 = texels + offset[2 * pair];
        const std::uint32_t* p1 = texels + offset[2 * pair + 1];
        // [left, left', right, right'] of the top and the bottom row, as 32-bit texels.
        const __m128i top = _mm_shuffle_epi32(
            _mm_unpacklo_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p0)),
                               _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p1))),
            _MM_SHUFFLE(3, 1, 2, 0));
        const __m128i bottom = _mm_shuffle_epi32(
            _mm_unpacklo_epi64(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(p0 + stride)),
                               _mm_loadl_epi64(reinterpret_cast<const __m128i*>(p1 + stride))),
            _MM_SHUFFLE(3, 1, 2, 0));
        const __m128i w = wy[pair], iw = _mm_sub_epi16(full, w);
        // Vertical, then horizontal: (p * (256 - w) + q * w + 128) >> 8 in 16-bit lanes (no
        // overflow: at most 255 * 256 + 128).
        const __m128i left = _mm_srli_epi16(
            _mm_add_epi16(_mm_add_epi16(_mm_mullo_epi16(_mm_unpacklo_epi8(top, zero), iw),
                                        _mm_mullo_epi16(_mm_unpacklo_epi8(bottom, zero), w)),
                          half),
            8);
        const __m128i right = _mm_srli_epi16(
            _mm_add_epi16(_mm_add_epi16(_mm_mullo_epi16(_mm_unpackhi_epi8(top, zero), iw),
                                        _mm_mullo_epi16(_mm_unpackhi_epi8(bottom, zero), w)),
                          half),
            8);
        const __m128i u = wx[pair], iu = _mm_sub_epi16(full, u);
        result[pair] = _mm_srli_epi16(
            _mm_add_epi16(_mm_add_epi16(_mm_mullo_epi16(left, iu), _mm_mullo_epi16(right, u)),
                          half),
            8);
    }
    c01 = result[0];
    c23 = result[1];
}

/// The span in groups of 4 pixels while more than 4 remain (each group writes 4 bytes per pixel,
/// the 4th byte lands on the next pixel of the span, rewritten later), the rest scalar.
inline void span_sse2(const std::uint32_t* a, const std::uint32_t* b, int stride, Span& s,
                      std::uint32_t blend, std::uint8_t* dst, int count) {
    const __m128i row_weight = _mm_set1_epi32((stride << 16) | 1);
    const __m128i wb = _mm_set1_epi16(static_cast<short>(blend));
    const __m128i iwb = _mm_set1_epi16(static_cast<short>(256 - blend));
    const __m128i half = _mm_set1_epi16(128);
    auto ramp = [&](int v, int step) {
        return _mm_setr_epi32(v, v + step, v + 2 * step, v + 3 * step);
    };
    __m128i AX = ramp(s.ax, s.step_ax), AY = ramp(s.ay, s.step_ay);
    __m128i BX = ramp(s.bx, s.step_bx), BY = ramp(s.by, s.step_by);
    const __m128i step4_ax = _mm_set1_epi32(4 * s.step_ax),
                  step4_ay = _mm_set1_epi32(4 * s.step_ay);
    const __m128i step4_bx = _mm_set1_epi32(4 * s.step_bx),
                  step4_by = _mm_set1_epi32(4 * s.step_by);
    int k = 0;
    for (; count - k > 4; k += 4, dst += 12) {
        __m128i a01, a23, b01, b23;
        sample4_sse2(a, stride, AX, AY, row_weight, a01, a23);
        sample4_sse2(b, stride, BX, BY, row_weight, b01, b23);
        const __m128i c01 = _mm_srli_epi16(
            _mm_add_epi16(_mm_add_epi16(_mm_mullo_epi16(a01, iwb), _mm_mullo_epi16(b01, wb)), half),
            8);
        const __m128i c23 = _mm_srli_epi16(
            _mm_add_epi16(_mm_add_epi16(_mm_mullo_epi16(a23, iwb), _mm_mullo_epi16(b23, wb)), half),
            8);
        const __m128i c = _mm_packus_epi16(c01, c23);
        const std::uint32_t p0 = static_cast<std::uint32_t>(_mm_cvtsi128_si32(c));
        const std::uint32_t p1 =
            static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_srli_si128(c, 4)));
        const std::uint32_t p2 =
            static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_srli_si128(c, 8)));
        const std::uint32_t p3 =
            static_cast<std::uint32_t>(_mm_cvtsi128_si32(_mm_srli_si128(c, 12)));
        std::memcpy(dst, &p0, 4);
        std::memcpy(dst + 3, &p1, 4);
        std::memcpy(dst + 6, &p2, 4);
        std::memcpy(dst + 9, &p3, 4);
        AX = _mm_add_epi32(AX, step4_ax);
        AY = _mm_add_epi32(AY, step4_ay);
        BX = _mm_add_epi32(BX, step4_bx);
        BY = _mm_add_epi32(BY, step4_by);
    }
    s.ax += k * s.step_ax;
    s.ay += k * s.step_ay;
    s.bx += k * s.step_bx;
    s.by += k * s.step_by;
    span_scalar(a, b, stride, s, blend, dst, count - k);
}
#endif

#if defined(FACETWEEN_WARP_AVX2)
/// Bilinear samples of 4 consecutive span pixels in one image (X, Y: their 16.16 coordinates),
/// with 6-bit fractions: 16-bit RGBX in units of 1/64 grey level, [p0 p1 | p2 p3]. Built to keep
/// the shuffle port free: texel pairs are gathered by 16-byte loads and blends (a second pixel's
/// pair is loaded from 2 texels before it, so that it lands in the upper half), the horizontal
/// step is a multiply-add of interleaved bytes, the vertical one a rounded high multiply.
__attribute__((target("avx2"), always_inline)) inline __m256i sample4_avx2(
    const std::uint32_t* texels, int stride, __m128i X, __m128i Y) {
    const __m128i low16 = _mm_set1_epi32(0xFFFF);
    const __m128i frac_mask = _mm_set1_epi32(63);
    // Texel offsets y * stride + x through one 16-bit multiply-add per lane.
    const __m128i xy = _mm_or_si128(_mm_and_si128(_mm_srai_epi32(X, 16), low16),
                                    _mm_slli_epi32(_mm_srai_epi32(Y, 16), 16));
    alignas(16) std::int32_t o[4];
    _mm_store_si128(reinterpret_cast<__m128i*>(o),
                    _mm_madd_epi16(xy, _mm_set1_epi32((stride << 16) | 1)));
    // Bytes of left and right interleaved per channel: [l.r r.r l.g r.g ...] per pixel.
    const __m256i interleave =
        _mm256_setr_epi8(0, 4, 1, 5, 2, 6, 3, 7, 8, 12, 9, 13, 10, 14, 11, 15, 0, 4, 1, 5, 2, 6, 3,
                         7, 8, 12, 9, 13, 10, 14, 11, 15);
    const __m256i top = _mm256_shuffle_epi8(pair_rows(texels, o), interleave);
    const __m256i bottom = _mm256_shuffle_epi8(pair_rows(texels + stride, o), interleave);
    // Weights per pixel, repeated over its 4 channels: bytes (64 - fx, fx) for the horizontal
    // multiply-add, 16-bit fy * 512 for the vertical rounded multiply (fy * 512 / 32768 = fy / 64).
    const __m128i fx = _mm_and_si128(_mm_srli_epi32(X, 10), frac_mask);
    const __m128i fy = _mm_and_si128(_mm_srli_epi32(Y, 10), frac_mask);
    const __m128i wx = _mm_or_si128(_mm_sub_epi32(_mm_set1_epi32(64), fx), _mm_slli_epi32(fx, 8));
    const __m128i wy = _mm_slli_epi32(fy, 9);
    const __m256i spread = _mm256_setr_epi32(0, 0, 1, 1, 2, 2, 3, 3);
    const __m256i u = _mm256_permutevar8x32_epi32(
        _mm256_castsi128_si256(_mm_or_si128(wx, _mm_slli_epi32(wx, 16))), spread);
    const __m256i w = _mm256_permutevar8x32_epi32(
        _mm256_castsi128_si256(_mm_or_si128(wy, _mm_slli_epi32(wy, 16))), spread);
    const __m256i h_top = _mm256_maddubs_epi16(top, u);  // colour * 64, at most 16320
    const __m256i h_bottom = _mm256_maddubs_epi16(bottom, u);
    return _mm256_add_epi16(h_top, _mm256_mulhrs_epi16(_mm256_sub_epi16(h_bottom, h_top), w));
}

/// The span kernel of span_sse2 with 256-bit registers: the 4 pixels of a group in one register
/// (pixels 0-1 in the low 128-bit lane, 2-3 in the high one), 6-bit sample fractions. The last
/// 1-4 pixels are a group too, with the coordinates of the lanes past the span's end clamped
/// into [0, max_x] x [0, max_y] and only the span's pixels stored.
__attribute__((target("avx2"))) void span_avx2(const std::uint32_t* a, const std::uint32_t* b,
                                               int stride, int max_x, int max_y, Span& s,
                                               std::uint32_t blend, std::uint8_t* dst, int count) {
    // Blend weight t as a rounded high multiply: blend * 128 / 32768 = blend / 256 (t = 1 as
    // 32767 / 32768, off by less than 1/64 grey level).
    const __m256i wb =
        _mm256_set1_epi16(static_cast<short>(std::min<std::uint32_t>(blend << 7, 32767)));
    const __m256i round = _mm256_set1_epi16(32);
    auto ramp = [](int v, int step) {
        return _mm_setr_epi32(v, v + step, v + 2 * step, v + 3 * step);
    };
    __m128i AX = ramp(s.ax, s.step_ax), AY = ramp(s.ay, s.step_ay);
    __m128i BX = ramp(s.bx, s.step_bx), BY = ramp(s.by, s.step_by);
    const __m128i step4_ax = _mm_set1_epi32(4 * s.step_ax);
    const __m128i step4_ay = _mm_set1_epi32(4 * s.step_ay);
    const __m128i step4_bx = _mm_set1_epi32(4 * s.step_bx);
    const __m128i step4_by = _mm_set1_epi32(4 * s.step_by);
    const __m128i zero = _mm_setzero_si128();
    const __m128i limit_x = _mm_set1_epi32(max_x), limit_y = _mm_set1_epi32(max_y);
    for (int k = 0; k < count; k += 4, dst += 12) {
        const bool last = count - k <= 4;
        if (last) {  // lanes past the span's end may leave the frame: keep their reads inside
            AX = _mm_min_epi32(_mm_max_epi32(AX, zero), limit_x);
            AY = _mm_min_epi32(_mm_max_epi32(AY, zero), limit_y);
            BX = _mm_min_epi32(_mm_max_epi32(BX, zero), limit_x);
            BY = _mm_min_epi32(_mm_max_epi32(BY, zero), limit_y);
        }
        const __m256i ca = sample4_avx2(a, stride, AX, AY), cb = sample4_avx2(b, stride, BX, BY);
        const __m256i c = _mm256_srai_epi16(
            _mm256_add_epi16(
                _mm256_add_epi16(ca, _mm256_mulhrs_epi16(_mm256_sub_epi16(cb, ca), wb)), round),
            6);
        const __m256i packed = _mm256_packus_epi16(c, c);  // per lane: [p p' p p'] bytes
        const __m128i low = _mm256_castsi256_si128(packed);
        const __m128i high = _mm256_extracti128_si256(packed, 1);
        const std::uint32_t q[4] = {static_cast<std::uint32_t>(_mm_cvtsi128_si32(low)),
                                    static_cast<std::uint32_t>(_mm_extract_epi32(low, 1)),
                                    static_cast<std::uint32_t>(_mm_cvtsi128_si32(high)),
                                    static_cast<std::uint32_t>(_mm_extract_epi32(high, 1))};
        if (!last) {
            // 4 bytes per pixel: the 4th lands on the next pixel of the span, rewritten next.
            std::memcpy(dst, &q[0], 4);
            std::memcpy(dst + 3, &q[1], 4);
            std::memcpy(dst + 6, &q[2], 4);
            std::memcpy(dst + 9, &q[3], 4);
        } else {
            for (int j = 0; j < count - k; ++j)
                store(dst + 3 * j, q[j]);
        }
        AX = _mm_add_epi32(AX, step4_ax);
        AY = _mm_add_epi32(AY, step4_ay);
        BX = _mm_add_epi32(BX, step4_bx);
        BY = _mm_add_epi32(BY, step4_by);
    }
}

/// The AVX2 kernel is used where the CPU has AVX2, unless FACETWEEN_NO_AVX2 is set to a value
/// other than 0 (then the SSE2 kernel runs: for comparing the two, and for tests of the SSE2 one).
bool use_avx2() {
    static const bool has = __builtin_cpu_supports("avx2");
    if (!has)
        return false;
    const char* off = std::getenv("FACETWEEN_NO_AVX2");
    return !(off && *off && std::strcmp(off, "0") != 0);
}
#endif

/// True when the triangle q has positive signed area, clearly away from degenerate (the same
/// threshold as affine_from, so a positive triangle always gets its maps).
inline bool positive(const Eigen::Vector2f q[3]) {
    Eigen::Matrix2f from;
    from << q[1] - q[0], q[2] - q[0];
    const float scale = from.cwiseAbs().maxCoeff();
    return from.determinant() > 1e-6f * scale * scale;
}

/// The affine map M (2 x 3) with M [q_k; 1] = p_k for the three corners; false if degenerate.
/// Solved on edge vectors relative to the first corner, so that identical triangles give the
/// identity to float precision (the morph then returns its input at t = 0 and t = 1).
bool affine_from(const Eigen::Vector2f q[3], const Eigen::Vector2f p[3],
                 Eigen::Matrix<float, 2, 3>& m) {
    Eigen::Matrix2f from, to;
    from << q[1] - q[0], q[2] - q[0];
    to << p[1] - p[0], p[2] - p[0];
    const float det = from.determinant();
    const float scale = from.cwiseAbs().maxCoeff();
    if (!(std::abs(det) > 1e-6f * scale * scale))
        return false;
    const Eigen::Matrix2f linear = to * from.inverse();
    m.leftCols<2>() = linear;
    m.col(2) = p[0] - linear * q[0];
    return true;
}

}  // namespace

PiecewiseAffineMorph::PiecewiseAffineMorph(const Image& a, const Image& b,
                                           std::vector<Eigen::Vector2f> points_a,
                                           std::vector<Eigen::Vector2f> points_b,
                                           MatrixX3i triangles)
    : points_a_(std::move(points_a)),
      points_b_(std::move(points_b)),
      triangles_(std::move(triangles)) {
    if (a.empty() || b.empty())
        fail(ErrorKind::usage, "morph: an input image is empty");
    if (a.channels != 3 || b.channels != 3)
        fail(ErrorKind::usage, "morph: images must be RGB (3 channels), got {} and {}", a.channels,
             b.channels);
    if (a.width != b.width || a.height != b.height)
        fail(ErrorKind::usage, "morph: images differ in size ({} x {} and {} x {})", a.width,
             a.height, b.width, b.height);
    if (a.pixels.size() != a.row_stride() * a.height ||
        b.pixels.size() != b.row_stride() * b.height)
        fail(ErrorKind::usage, "morph: image pixel buffer does not match its size");
    if (points_a_.size() != points_b_.size())
        fail(ErrorKind::usage, "morph: {} points in a but {} in b", points_a_.size(),
             points_b_.size());
    for (std::size_t i = 0; i < points_a_.size(); ++i)
        if (!points_a_[i].allFinite() || !points_b_[i].allFinite())
            fail(ErrorKind::usage, "morph: point {} is not finite", i);
    const int n = static_cast<int>(points_a_.size());
    for (Eigen::Index f = 0; f < triangles_.rows(); ++f)
        for (int k = 0; k < 3; ++k)
            if (triangles_(f, k) < 0 || triangles_(f, k) >= n)
                fail(ErrorKind::usage, "morph: triangle {} refers to point {} of {}", f,
                     triangles_(f, k), n);
    width_ = a.width;
    height_ = a.height;
    stride_ = width_ + 2;
    a_ = padded_rgbx(a);
    b_ = padded_rgbx(b);
    fixed_border_ = has_fixed_border();
}

bool PiecewiseAffineMorph::has_fixed_border() const {
    // The triangles at the midway positions must all be positive and their outline (edges used
    // by one triangle only) must run along the image frame [-0.5, width - 0.5] x [-0.5,
    // height - 0.5] through points that do not move. Then, at any t where every triangle is still
    // positive, the warp maps the frame onto itself one-to-one (its degree is 1 everywhere and no
    // triangle counts negatively), so the triangles tile the image and cover every pixel once.
    if (triangles_.rows() == 0)
        return false;
    const float left = -0.5f, top = -0.5f, right = width_ - 0.5f, bottom = height_ - 0.5f;
    auto on_frame_side = [&](const Eigen::Vector2f& p, const Eigen::Vector2f& q) {
        return (p.x() == left && q.x() == left) || (p.x() == right && q.x() == right) ||
               (p.y() == top && q.y() == top) || (p.y() == bottom && q.y() == bottom);
    };
    std::vector<std::pair<int, int>> edges;
    edges.reserve(static_cast<std::size_t>(triangles_.rows()) * 3);
    double area = 0;
    for (Eigen::Index f = 0; f < triangles_.rows(); ++f) {
        Eigen::Vector2f q[3];
        for (int k = 0; k < 3; ++k) {
            const int i = triangles_(f, k);
            q[k] = 0.5f * (points_a_[i] + points_b_[i]);
        }
        if (!positive(q))
            return false;
        const Eigen::Vector2f e1 = q[1] - q[0], e2 = q[2] - q[0];
        area += 0.5 * (double(e1.x()) * e2.y() - double(e1.y()) * e2.x());
        for (int k = 0; k < 3; ++k) {
            const int i = triangles_(f, k), j = triangles_(f, (k + 1) % 3);
            edges.emplace_back(std::min(i, j), std::max(i, j));
        }
    }
    std::sort(edges.begin(), edges.end());
    for (std::size_t e = 0; e < edges.size();) {
        std::size_t same = e + 1;
        while (same < edges.size() && edges[same] == edges[e])
            ++same;
        if (same - e > 2)
            return false;  // an edge shared by three triangles: not a planar triangulation
        if (same - e == 1) {
            const auto [i, j] = edges[e];
            if (points_a_[i] != points_b_[i] || points_a_[j] != points_b_[j] ||
                !on_frame_side(points_a_[i], points_a_[j]))
                return false;
        }
        e = same;
    }
    // The outline is on the frame; the triangles fill it exactly once.
    const double frame_area = double(width_) * height_;
    return std::abs(area - frame_area) <= 1e-4 * frame_area;
}

void PiecewiseAffineMorph::frame(float t, Image& out) const {
    if (out.width != width_ || out.height != height_ || out.channels != 3 ||
        out.pixels.size() != static_cast<std::size_t>(width_) * height_ * 3)
        fail(ErrorKind::usage, "morph: output buffer is {} x {} x {}, expected {} x {} x 3",
             out.width, out.height, out.channels, width_, height_);
    t = std::isfinite(t) ? std::clamp(t, 0.0f, 1.0f) : 0.0f;
    const bool tiles = tiles_at(t);
    const int bands = (height_ + band_rows - 1) / band_rows;
    cv::parallel_for_(cv::Range(0, bands), [&](const cv::Range& range) {
        for (int band = range.start; band < range.end; ++band)
            render_band(t, tiles, band * band_rows, std::min(height_, (band + 1) * band_rows), out);
    });
}

bool PiecewiseAffineMorph::tiles_at(float t) const {
    if (!fixed_border_)
        return false;
    for (Eigen::Index f = 0; f < triangles_.rows(); ++f) {
        Eigen::Vector2f q[3];
        for (int k = 0; k < 3; ++k) {
            const int i = triangles_(f, k);
            q[k] = (1.0f - t) * points_a_[i] + t * points_b_[i];
        }
        if (!positive(q))
            return false;
    }
    return true;
}

void PiecewiseAffineMorph::render_band(float t, bool tiles, int y_begin, int y_end,
                                       Image& out) const {
    const std::uint32_t blend = static_cast<std::uint32_t>(std::lround(t * 256.0f));
    if (!tiles) {
        // Some triangle folds over at this t (landmarks cross), so some pixels may be covered by
        // no triangle: they get the plain cross-fade of the two images instead of black.
        for (int y = y_begin; y < y_end; ++y) {
            const std::uint32_t* row_a =
                a_.data() + guard + static_cast<std::size_t>(y + 1) * stride_ + 1;
            const std::uint32_t* row_b =
                b_.data() + guard + static_cast<std::size_t>(y + 1) * stride_ + 1;
            std::uint8_t* dst = out.at(0, y);
            for (int x = 0; x < width_; ++x, dst += 3)
                store(dst, lerp_rgbx(row_a[x], row_b[x], blend));
        }
    }
    const SpanContext context = span_context();
    // The band's triangles are set up once, then drawn row by row in order of their left end:
    // each row then reads both images left to right, which the hardware prefetcher follows
    // (triangle by triangle, every span would start with cache misses). A band that meets more
    // triangles than the table holds draws the rest triangle by triangle.
    constexpr int table_size = 256;
    TriangleSetup table[table_size];
    int used = 0;
    for (Eigen::Index f = 0; f < triangles_.rows(); ++f) {
        TriangleSetup setup;
        if (!set_up(static_cast<int>(f), t, y_begin, y_end, setup))
            continue;
        if (used < table_size) {
            // Insertion by left end (bands meet a few hundred triangles at most).
            int k = used++;
            for (; k > 0 && table[k - 1].x_min > setup.x_min; --k)
                table[k] = table[k - 1];
            table[k] = setup;
        } else {
            for (int y = setup.row_first; y < setup.row_last; ++y)
                draw_span(setup, y, blend, context, out);
        }
    }
    for (int y = y_begin; y < y_end; ++y) {
#if defined(__SSE2__)
        // The warp moves texels by a few rows at most: fetch both images' rows a little ahead
        // (the spans of a row start with cache misses otherwise, more so on a busy core).
        if (y + prefetch_rows <= height_) {
            const std::size_t row = guard + static_cast<std::size_t>(y + prefetch_rows) * stride_;
            for (int x = 0; x < stride_; x += 16) {
                _mm_prefetch(reinterpret_cast<const char*>(a_.data() + row + x), _MM_HINT_T0);
                _mm_prefetch(reinterpret_cast<const char*>(b_.data() + row + x), _MM_HINT_T0);
            }
        }
#endif
        for (int k = 0; k < used; ++k)
            if (y >= table[k].row_first && y < table[k].row_last)
                draw_span(table[k], y, blend, context, out);
    }
}

PiecewiseAffineMorph::SpanContext PiecewiseAffineMorph::span_context() const {
    SpanContext c;
    // Sample coordinates are shifted by the one-texel frame; any value in [0, max] is safe.
    c.max_x = ((width_ + 1) << 16) - 1;
    c.max_y = ((height_ + 1) << 16) - 1;
    // The SIMD kernels form texel offsets with 16-bit multiplies.
    c.simd = stride_ < 32768 && height_ + 2 < 32768;
#if defined(FACETWEEN_WARP_AVX2)
    c.avx2 = c.simd && use_avx2();
#endif
    return c;
}

bool PiecewiseAffineMorph::set_up(int f, float t, int y_begin, int y_end,
                                  TriangleSetup& setup) const {
    Eigen::Vector2f q[3], pa[3], pb[3];
    for (int k = 0; k < 3; ++k) {
        const int i = triangles_(f, k);
        pa[k] = points_a_[i];
        pb[k] = points_b_[i];
        q[k] = (1.0f - t) * pa[k] + t * pb[k];
    }
    const float y_min = std::min({q[0].y(), q[1].y(), q[2].y()});
    const float y_max = std::max({q[0].y(), q[1].y(), q[2].y()});
    // Rows whose pixel centre y satisfies y_min <= y < y_max.
    setup.row_first = std::max(y_begin, static_cast<int>(std::ceil(y_min)));
    setup.row_last = std::min(y_end, static_cast<int>(std::ceil(y_max)));
    if (setup.row_first >= setup.row_last)
        return false;
    if (!affine_from(q, pa, setup.to_a) || !affine_from(q, pb, setup.to_b))
        return false;
    // Sort corners top to bottom (ties by x) so shared edges are evaluated identically.
    int order[3] = {0, 1, 2};
    std::sort(order, order + 3, [&](int i, int j) { return before(q[i], q[j]); });
    for (int k = 0; k < 3; ++k)
        setup.v[k] = q[order[k]];
    setup.x_min = std::min({q[0].x(), q[1].x(), q[2].x()});
    constexpr float fixed = 65536.0f;
    setup.step_ax = static_cast<int>(std::lround(setup.to_a(0, 0) * fixed));
    setup.step_ay = static_cast<int>(std::lround(setup.to_a(1, 0) * fixed));
    setup.step_bx = static_cast<int>(std::lround(setup.to_b(0, 0) * fixed));
    setup.step_by = static_cast<int>(std::lround(setup.to_b(1, 0) * fixed));
    return true;
}

void PiecewiseAffineMorph::draw_span(const TriangleSetup& setup, int y, std::uint32_t blend,
                                     const SpanContext& c, Image& out) const {
    const Eigen::Vector2f &v0 = setup.v[0], &v1 = setup.v[1], &v2 = setup.v[2];
    const float yf = static_cast<float>(y);
    const float x_long = edge_x(v0, v2, yf);
    const float x_short = yf < v1.y() ? edge_x(v0, v1, yf) : edge_x(v1, v2, yf);
    const int x_first = std::max(0, static_cast<int>(std::ceil(std::min(x_long, x_short))));
    const int x_last = std::min(width_, static_cast<int>(std::ceil(std::max(x_long, x_short))));
    if (x_first >= x_last)
        return;
    constexpr float fixed = 65536.0f;
    const Eigen::Matrix<float, 2, 3>& to_a = setup.to_a;
    const Eigen::Matrix<float, 2, 3>& to_b = setup.to_b;
    const float xf = static_cast<float>(x_first);
    // Rounded to nearest (all values are positive inside the frame; clamped below otherwise).
    auto fixed_point = [](float v) { return static_cast<int>(std::floor(v * fixed + 0.5f)); };
    Span span{};
    span.step_ax = setup.step_ax;
    span.step_ay = setup.step_ay;
    span.step_bx = setup.step_bx;
    span.step_by = setup.step_by;
    span.ax = fixed_point(to_a(0, 0) * xf + to_a(0, 1) * yf + to_a(0, 2) + 1.0f);
    span.ay = fixed_point(to_a(1, 0) * xf + to_a(1, 1) * yf + to_a(1, 2) + 1.0f);
    span.bx = fixed_point(to_b(0, 0) * xf + to_b(0, 1) * yf + to_b(0, 2) + 1.0f);
    span.by = fixed_point(to_b(1, 0) * xf + to_b(1, 1) * yf + to_b(1, 2) + 1.0f);
    std::uint8_t* dst = out.at(x_first, y);
    const int count = x_last - x_first, n = count - 1;
    const int max_x = c.max_x, max_y = c.max_y;
    // Coordinates are linear along the span: both ends inside means all inside.
    const bool inside =
        in_range(span.ax, max_x) && in_range(span.ay, max_y) && in_range(span.bx, max_x) &&
        in_range(span.by, max_y) && in_range(span.ax + n * span.step_ax, max_x) &&
        in_range(span.ay + n * span.step_ay, max_y) &&
        in_range(span.bx + n * span.step_bx, max_x) && in_range(span.by + n * span.step_by, max_y);
    if (inside) {
#if defined(FACETWEEN_WARP_AVX2)
        if (c.avx2) {
            span_avx2(a_.data() + guard, b_.data() + guard, stride_, max_x, max_y, span, blend, dst,
                      count);
            return;
        }
#endif
#if defined(__SSE2__)
        if (c.simd) {
            span_sse2(a_.data() + guard, b_.data() + guard, stride_, span, blend, dst, count);
            return;
        }
#endif
        span_scalar(a_.data() + guard, b_.data() + guard, stride_, span, blend, dst, count);
        return;
    }
    for (int x = x_first; x < x_last; ++x) {
        const std::uint32_t ca = sample(a_.data() + guard, stride_, std::clamp(span.ax, 0, max_x),
                                        std::clamp(span.ay, 0, max_y));
        const std::uint32_t cb = sample(b_.data() + guard, stride_, std::clamp(span.bx, 0, max_x),
                                        std::clamp(span.by, 0, max_y));
        store(dst, lerp_rgbx(ca, cb, blend));
        dst += 3;
        span.ax += span.step_ax;
        span.ay += span.step_ay;
        span.bx += span.step_bx;
        span.by += span.step_by;
    }
}

}  // namespace facetween::morph
