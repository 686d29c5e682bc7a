#include "facetween/animate/easing.hpp"

#include <algorithm>
#include <cmath>

#include "facetween/core/error.hpp"

namespace facetween::animate {

Easing parse_easing(std::string_view name) {
    if (name == "linear")
        return Easing::linear;
    if (name == "smoothstep")
        return Easing::smoothstep;
    if (name == "ease-in-out")
        return Easing::ease_in_out;
    fail(ErrorKind::usage, "unknown easing '{}' (expected linear, smoothstep or ease-in-out)",
         name);
}

std::string_view easing_name(Easing easing) noexcept {
    switch (easing) {
        case Easing::linear:
            return "linear";
        case Easing::smoothstep:
            return "smoothstep";
        case Easing::ease_in_out:
            return "ease-in-out";
    }
    return "linear";
}

float ease(Easing easing, float t) noexcept {
    // Written as !(t > 0) so that NaN lands on 0 too.
    if (!(t > 0.0f))
        return 0.0f;
    if (t >= 1.0f)
        return 1.0f;
    switch (easing) {
        case Easing::linear:
            return t;
        case Easing::smoothstep:
            return t * t * (3.0f - 2.0f * t);
        case Easing::ease_in_out: {
            if (t < 0.5f)
                return 4.0f * t * t * t;
            const float u = 2.0f - 2.0f * t;
            return 1.0f - 0.5f * u * u * u;
        }
    }
    return t;
}

std::vector<float> frame_times(int count, Easing easing, bool ping_pong) {
    constexpr int max_count = 100000;
    if (count < 2 || count > max_count) {
        fail(ErrorKind::usage, "frame count {} is out of range (expected 2 to {})", count,
             max_count);
    }
    std::vector<float> times;
    times.reserve(ping_pong ? 2 * static_cast<std::size_t>(count) - 2
                            : static_cast<std::size_t>(count));
    const double last = count - 1;
    for (int i = 0; i < count; ++i) {
        // The ends are set exactly, not computed, so frame 0 is A and the last is B bit for bit.
        const float t = i == 0 ? 0.0f : i == count - 1 ? 1.0f : static_cast<float>(i / last);
        times.push_back(ease(easing, t));
    }
    if (ping_pong) {
        for (int i = count - 2; i >= 1; --i)
            times.push_back(times[static_cast<std::size_t>(i)]);
    }
    return times;
}

}  // namespace facetween::animate
