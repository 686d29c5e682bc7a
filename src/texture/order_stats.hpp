#pragma once
// Internal to the texture module: order statistics of a few thousand values (the light's robust
// scale and bright level, the albedo gain, the fill measure's and the skin detail's medians).

#include <algorithm>
#include <cstddef>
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

}  // namespace facetween::texture::detail
