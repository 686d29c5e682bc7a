#include "facetween/render/options.hpp"

#include <cmath>

#include "facetween/core/error.hpp"

namespace facetween::render {

const char* shading_name(Shading shading) noexcept {
    switch (shading) {
        case Shading::relit:
            return "relit";
        case Shading::studio:
            return "studio";
        case Shading::photo:
            break;
    }
    return "photo";
}

Shading parse_shading(const std::string& text) {
    for (const Shading s : {Shading::photo, Shading::relit, Shading::studio})
        if (text == shading_name(s))
            return s;
    fail(ErrorKind::usage, "shading {}: expected photo, relit or studio", text);
}

void RenderOptions::validate() const {
    constexpr int max_size = 8192;
    if (width < 1 || width > max_size || height < 1 || height > max_size) {
        fail(ErrorKind::usage, "render size {} x {} is out of range (1 to {} pixels a side)", width,
             height, max_size);
    }
    if (!light_direction.allFinite() || !(light_direction.norm() > 1e-6f)) {
        fail(ErrorKind::usage, "light direction ({}, {}, {}) must be a finite non-zero vector",
             light_direction.x(), light_direction.y(), light_direction.z());
    }
    const auto check_weight = [](const char* name, float value) {
        if (!(value >= 0.0f) || !std::isfinite(value)) {
            fail(ErrorKind::usage, "{} {} must be a finite number >= 0", name, value);
        }
    };
    check_weight("ambient", ambient);
    check_weight("diffuse", diffuse);
    check_weight("specular", specular);
    if (!(shininess > 0.0f) || !std::isfinite(shininess)) {
        fail(ErrorKind::usage, "shininess {} must be a finite number > 0", shininess);
    }
    for (const float channel : background) {
        if (!(channel >= 0.0f && channel <= 1.0f)) {
            fail(ErrorKind::usage, "background colour channel {} is outside [0, 1]", channel);
        }
    }
    if (samples < 1 || samples > 16) {
        fail(ErrorKind::usage, "samples {} is out of range (1 to 16)", samples);
    }
}

}  // namespace facetween::render
