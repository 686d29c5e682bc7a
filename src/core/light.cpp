// The sRGB tables.

#include "facetween/core/light.hpp"

namespace facetween {
namespace {

double decode(double v) {
    return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}
double encode(double v) {
    return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
}

SrgbTables make_tables() {
    SrgbTables t{};
    for (int i = 0; i < 256; ++i)
        t.to_linear[i] = static_cast<float>(decode(i / 255.0));
    for (int i = 0; i <= SrgbTables::encode_steps; ++i) {
        const double root = double(i) / SrgbTables::encode_steps;
        t.to_srgb[i] =
            static_cast<std::uint8_t>(std::clamp(std::lround(255 * encode(root * root)), 0L, 255L));
    }
    return t;
}

}  // namespace

const SrgbTables& srgb_tables() noexcept {
    static const SrgbTables tables = make_tables();
    return tables;
}

}  // namespace facetween
