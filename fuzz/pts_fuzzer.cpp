// libFuzzer target: the .pts parser on arbitrary text. Every input must parse or throw
// Error(input); what parses must survive format_pts -> parse_pts within the 3-decimal precision.

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "facetween/core/error.hpp"
#include "facetween/io/pts.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace facetween;
    const std::string text(reinterpret_cast<const char*>(data), size);
    std::vector<Eigen::Vector2f> points;
    try {
        points = io::parse_pts(text, "fuzz-input");
    } catch (const Error& e) {
        if (e.kind() != ErrorKind::input)
            std::abort();
        return 0;
    }
    const std::vector<Eigen::Vector2f> again = io::parse_pts(io::format_pts(points), "round-trip");
    if (again.size() != points.size())
        std::abort();
    for (std::size_t i = 0; i < points.size(); ++i) {
        for (int c = 0; c < 2; ++c) {
            const float a = points[i][c], b = again[i][c];
            if (!(std::fabs(a - b) <= 1e-3f + 4e-7f * (std::fabs(a) + 1.0f)))
                std::abort();
        }
    }
    return 0;
}
