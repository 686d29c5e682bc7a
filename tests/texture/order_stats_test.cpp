// The texture module's order statistics (src/texture/order_stats.hpp): the counting median of
// magnitudes against the partial sort's, value for value.

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include "order_stats.hpp"

namespace facetween::texture {
namespace {

void expect_same_median(const std::vector<float>& values) {
    const float counted = detail::nonnegative_median(values);
    const float sorted = detail::median(values);
    EXPECT_EQ(std::bit_cast<std::uint32_t>(counted), std::bit_cast<std::uint32_t>(sorted))
        << values.size() << " values: " << counted << " vs " << sorted;
}

TEST(OrderStats, TheCountingMedianIsThePartialSorts) {
    EXPECT_EQ(detail::nonnegative_median({}), 0.0f);
    expect_same_median({3.0f});
    expect_same_median({2.0f, 1.0f});
    expect_same_median({0.0f, 0.0f, 0.0f});
    expect_same_median({0.0f, 1e-40f, 1e-38f, 5.0f});  // zero, a denormal, the smallest normal
    expect_same_median({1.0f, std::numeric_limits<float>::infinity(), 2.0f});
    std::mt19937 rng(7);
    for (const std::size_t n : {5u, 10u, 101u, 1000u, 8192u, 10027u}) {
        // Residual-like magnitudes spread over decades, values close together (many in the
        // median's bin), and many exact repeats.
        std::vector<float> spread(n), close(n), repeated(n);
        std::lognormal_distribution<float> wide(-4.0f, 2.0f);
        std::uniform_real_distribution<float> narrow(0.5f, 0.52f);
        std::uniform_int_distribution<int> few(0, 3);
        for (std::size_t i = 0; i < n; ++i) {
            spread[i] = wide(rng);
            close[i] = narrow(rng);
            repeated[i] = 0.25f * float(few(rng));
        }
        expect_same_median(spread);
        expect_same_median(close);
        expect_same_median(repeated);
    }
}

}  // namespace
}  // namespace facetween::texture
