#pragma once
// The face in its photo: a face rendered through the photo's own camera composited into the
// photo, the photo around the face warped as the face's outline moves, so that an opening jaw
// drags the chin and the neck with it while the background stays where it is.

#include <memory>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"

namespace facetween::morph {

struct InPhotoOptions {
    /// The width of the matte's soft edge, inside the face's outline, as a fraction of the face's
    /// radius (at least 1.5 pixels): the render blends into the photo over it.
    float feather = 0.05f;
    /// Where the surroundings stop following the face: a fixed ring at this multiple of the
    /// outline's distance from the face's centre (the photo beyond it is never changed).
    float ring = 1.7f;
    /// About this many points of the outline drive the warp.
    int outline_points = 64;
    /// Interior points: one per cell of a grid this fraction of the face's radius wide (at least
    /// 6 pixels), the face's surface moving the photo's pixels with it.
    float interior_spacing = 0.1f;
    /// How much the face's look must change from the base (grey levels, the largest channel,
    /// slightly blurred) before the render replaces the photo's own pixels: below change_low the
    /// photo carries the change (its own detail, the render's difference added), above
    /// change_high the render is drawn (teeth showing, lids closing), smoothly between.
    float change_low = 12.0f;
    float change_high = 40.0f;
    /// A pixel inside the face whose colour in the photo differs from the face rendered at the
    /// base by more than this (grey levels, 0..255, after a slight blur), in a region that
    /// reaches the face's outline, is something in front of the face (hair over the forehead, a
    /// hand): the photo is kept there, warped like its surroundings.
    float occlusion_threshold = 40.0f;
    /// Throws Error(usage) naming the first field out of range.
    void validate() const;
};

/// Projected points: pixel x, y (0-based: the centre of the top-left pixel is (0, 0)) and depth
/// (larger = closer to the camera, as PhotoCamera::project gives them).
using ProjectedPoints = std::vector<Eigen::Vector3f>;

/// The compositor of one photo. Built once from the photo and the face rendered at the base (the
/// t of that photo: 0 for photo A), then frame() makes any frame from the face rendered at t.
///
/// A frame is the photo warped piecewise-affinely over a Delaunay triangulation of control
/// points (the face's silhouette at the base, each tied to the nearest projected point; one
/// visible point per cell of a grid over the face), a fixed ring around them and the image
/// border, the control points moved to where their points project at t: the surroundings follow
/// the outline, the photo's own pixels follow the face's surface. Over the face, the photo's
/// pixels carry the render's change since the base (face at t - face at the base, moved with the
/// warp) where that change is small, and the render itself is drawn where it is large (an open
/// mouth's teeth, closing lids), its colour corrected by the smooth difference between the photo
/// and the face at the base. The face meets the photo over a matte that falls to 0 at the
/// silhouette over the feather, and is 0 where the photo held something in front of the face.
/// At the base the frame is the photo.
class InPhotoComposite {
public:
    /// `photo` RGB; `face` the face rendered at the base through the photo's camera, RGBA of the
    /// photo's size, alpha its coverage; `points` where the mesh's vertices (the caller's choice,
    /// the same in every frame: typically the skin's) project at the base. Throws Error(usage)
    /// for mismatched sizes or channels, no points, a point that is not finite, no point on the
    /// face's silhouette, or a face that covers fewer than 64 pixels of the photo.
    InPhotoComposite(const Image& photo, const Image& face, const ProjectedPoints& points,
                     const InPhotoOptions& options = {});
    ~InPhotoComposite();
    InPhotoComposite(InPhotoComposite&&) noexcept;
    InPhotoComposite& operator=(InPhotoComposite&&) noexcept;

    /// The frame of the face rendered at t (`face`, as in the constructor) whose vertices project
    /// to `points` (as many as the constructor's) into `out` (reshaped to the photo's size, RGB,
    /// only when it differs). Throws Error(usage) for mismatched sizes or too few points.
    void frame(const Image& face, const ProjectedPoints& points, Image& out) const;

    /// The indices into the points of the control points that drive the warp: the outline's
    /// first, then the interior's.
    const std::vector<int>& control() const noexcept;
    /// The smallest rectangle holding every pixel a frame with these points may change (whole
    /// pixels): the moving triangles at the base and at `points`. Outside it each frame is the
    /// photo, bit for bit.
    Rect changed_region(const ProjectedPoints& points) const;
    /// Over the face's silhouette at the base, where the photo is kept (255) or the face drawn
    /// (0), soft at its edge: the photo's occlusions.
    const Image& occlusion() const noexcept;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

}  // namespace facetween::morph
