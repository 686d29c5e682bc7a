#pragma once
// The camera of a photo's fit as report.json and fit.json record it.

#include <cmath>

#include <nlohmann/json.hpp>

#include "facetween/fit/fit.hpp"

namespace facetween::pipeline {

/// {"model", "scale" (px per mm at the model's origin), "translation" (where the origin
/// appears)} and for a pinhole "focal_px", "focal_35mm" (over the photo's diagonal),
/// "distance_mm" (camera to the model's origin), "principal_point", "focal_source" ("option",
/// "exif", "estimated").
inline nlohmann::json camera_json(const fit::PhotoFit& photo, int width, int height) {
    const PhotoCamera& c = photo.camera;
    nlohmann::json out = {{"model", c.perspective() ? "perspective" : "orthographic"},
                          {"scale", c.scale},
                          {"translation", {c.translation.x(), c.translation.y()}}};
    if (c.perspective()) {
        out["focal_px"] = c.focal_px();
        out["focal_35mm"] = focal_35mm_from_px(c.focal_px(), width, height);
        out["distance_mm"] = c.distance();
        out["principal_point"] = {c.principal_point.x(), c.principal_point.y()};
        out["focal_source"] = fit::focal_source_name(photo.focal_source);
    }
    return out;
}

}  // namespace facetween::pipeline
