#pragma once
// Internal to the texture module: order statistics of a few thousand values (the light's robust
// scale and bright level, the albedo gain, the fill measure's and the skin detail's medians).

#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace facetween::texture::detail {

/// The value at rank q (0..1) x (n - 1) of `values` (0 when empty).
template <typename T>
T percentile(std::vector<T> values, double q) {
    if (values.empty())
        return T(0);
    const auto at = values.begin() + static_cast<std::ptrdiff_t>(q * double(values.size() - 1));
    std::nth_element(values.begin(), at, values.end());
    return *at;
}

/// The value at rank n / 2 of `values` (the upper median; 0 when empty).
template <typename T>
T median(std::vector<T> values) {
    if (values.empty())
        return T(0);
    const auto mid = values.begin() + static_cast<std::ptrdiff_t>(values.size() / 2);
    std::nth_element(values.begin(), mid, values.end());
    return *mid;
}

/// median() of values that are all >= 0 (magnitudes), the same value, a few times faster for
/// thousands of values: the bits of a non-negative float order as its value does, so a count
/// of their top 12 bits (bins of a sixteenth of an octave) finds the bin holding rank n / 2,
/// and only that bin's values are partially sorted. (A negative value or a NaN falls in the
/// last bin: read safely, but the result then means nothing.)
inline float nonnegative_median(std::span<const float> values) {
    if (values.empty())
        return 0.0f;
    constexpr int shift = 19;
    constexpr std::uint32_t bins = 1u << (32 - 1 - shift);
    const auto bin_of = [](float v) {
        return std::min(std::bit_cast<std::uint32_t>(v) >> shift, bins - 1);
    };
    std::array<std::uint32_t, bins> count{};
    for (const float v : values)
        ++count[bin_of(v)];
    const std::size_t rank = values.size() / 2;
    std::size_t below = 0;
    std::uint32_t bin = 0;
    while (below + count[bin] <= rank)
        below += count[bin++];
    std::vector<float> in_bin;
    in_bin.reserve(count[bin]);
    for (const float v : values)
        if (bin_of(v) == bin)
            in_bin.push_back(v);
    const auto at = in_bin.begin() + static_cast<std::ptrdiff_t>(rank - below);
    std::nth_element(in_bin.begin(), at, in_bin.end());
    return *at;
}

}  // namespace facetween::texture::detail
