#pragma once
// Timing of the morph: easing curves and the sequence of interpolation parameters t, one per
// frame (paper: Interpolation of Mesh Coordinates uses t = 0, 0.1, ..., 1, i.e. linear timing).

#include <string_view>
#include <vector>

namespace facetween::animate {

/// How t advances over the frames. `linear` is the paper's; the others slow the start and end.
enum class Easing {
    linear,       ///< e(t) = t
    smoothstep,   ///< e(t) = 3t^2 - 2t^3
    ease_in_out,  ///< cubic ease-in-out: 4t^3 for t < 1/2, 1 - (2 - 2t)^3 / 2 after
};

/// Parses a command-line name: "linear", "smoothstep" or "ease-in-out".
/// Throws Error(usage) naming the value and the accepted names for anything else.
Easing parse_easing(std::string_view name);

/// The command-line name of `easing` (the inverse of parse_easing).
std::string_view easing_name(Easing easing) noexcept;

/// The eased parameter for t in [0, 1] (t outside is clamped; NaN gives 0). Every curve maps
/// 0 -> 0 and 1 -> 1 exactly and is monotonic non-decreasing.
float ease(Easing easing, float t) noexcept;

/// The t of every frame of an animation from A (t = 0) to B (t = 1): `count` frames at
/// ease(i / (count - 1)), i = 0 .. count - 1, so the first is exactly 0 and the last exactly 1.
/// With `ping_pong` the way back follows, without repeating either end: count - 2 more frames
/// running from just below 1 to just above 0, so the whole sequence (2 count - 2 frames) loops
/// seamlessly. Throws Error(usage) when count < 2 or count > 100000.
std::vector<float> frame_times(int count, Easing easing, bool ping_pong);

}  // namespace facetween::animate
