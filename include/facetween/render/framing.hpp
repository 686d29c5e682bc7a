#pragma once
// The camera of the rendered frames: which way it looks (View) and what it frames (Framing).
// Paper: Results (front and side views of each in-between model). The projection is
// orthographic: the face keeps its size when it turns, and the front view matches the photo's
// scaled orthographic camera used by the fit.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"

namespace facetween::render {

/// Where the camera sits around the face, in degrees. {0, 0} looks at the face from the front
/// (the camera on the model's +z axis, model y up on the picture). Positive yaw moves the camera
/// towards model +x (the subject's left cheek comes into view); positive pitch moves it up,
/// looking down on the face. The light turns with the camera (one frontal light).
struct View {
    double yaw_deg = 0;
    double pitch_deg = 0;
    /// Not a turn around the face but the photo itself: the face rendered through the photo's
    /// fitted camera into the photo (pipeline's in-photo frames; yaw and pitch unused).
    bool photo = false;
};

/// The front view, and the default side view of the paper-style sheets (yaw 60 degrees).
inline constexpr View front_view{0, 0};
inline constexpr View side_view{60, 0};

/// Views from their names, comma-separated: "front", "side", "photo" (the face in the photo, at
/// most once) or a yaw in degrees (-180..180), 1 to 4 of them ("front,side", "0,30,-30"). Throws Error(usage) saying what is wrong with
/// which item; the caller names where the text came from (a flag, a manifest column).
std::vector<View> parse_views(const std::string& text);

/// The framing of the views (core/geometry.hpp).
using Framing = facetween::Framing;

/// The framing of every vertex of every set: center = the middle of their common bounding box,
/// radius = 1.05 times the largest distance of a vertex from it (a 5% margin). Each set is #V x 3
/// (sets may differ in rows); null pointers are skipped. Throws Error(internal) when there is no
/// vertex at all or a coordinate is not finite. A single point gets radius 1.
Framing frame_meshes(const std::vector<const MatrixX3f*>& vertex_sets);

/// The 4 x 4 view_from_model transform of `view` around `framing`: a rotation about
/// framing.center, which lands at the view-space origin; view space has x right, y up and the
/// camera looking along -z (larger z = closer).
Eigen::Matrix4f view_from_model(const View& view, const Framing& framing);

/// The 4 x 4 orthographic clip_from_view projection of a width x height picture showing
/// [-radius, radius] on its shorter side, with depth [-radius, radius] (near = +radius).
/// `flip_y` turns the picture upside down (for reading GL pixels back top row first).
/// Throws Error(internal) for a non-positive size or radius.
Eigen::Matrix4f clip_from_view(const Framing& framing, int width, int height, bool flip_y = false);

}  // namespace facetween::render
