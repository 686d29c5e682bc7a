#pragma once
// The eyes and the mouth's interior put into a pair's scene: the parts' meshes
// (model/face_parts.hpp) placed from both fitted meshes and the photos (each eye's gaze from
// the iris found in the photo), their textures painted from the photos (the iris and sclera
// unwrapped from the photo that shows the eye best, the teeth's colour where a photo shows
// teeth) into free corners of the face textures. [paper: Discussion: eyeballs, teeth, tongue.]

#include <array>
#include <optional>

#include <Eigen/Core>

#include "facetween/core/camera.hpp"
#include "facetween/core/image.hpp"
#include "facetween/core/landmarks.hpp"
#include "facetween/model/face_parts.hpp"
#include "facetween/pipeline/prepare.hpp"

namespace facetween::pipeline {

/// An iris in a photo: centre and radius in pixels.
struct Iris {
    bool found = false;
    Eigen::Vector2f centre = Eigen::Vector2f::Zero();
    float radius = 0;
};

/// The iris of one eye (0: the right eye, ibug 37-42; 1: the left, 43-48) of `landmarks` in
/// `photo`: the darkest disc of radius 0.2 x the corner distance with at least a third of it
/// between the lids. Not found when the eye is closed (its aspect ratio under 0.2) or smaller
/// than 10 pixels across.
Iris find_iris(const Image& photo, const FaceLandmarks& landmarks, int eye);

/// What a photo shows between the lips: open, the share of the inner lips' polygon (ibug
/// 61-68) that is not lip (much darker than the lips, or teeth); teeth, their colour (RGB,
/// 0..255: the median of the pixels brighter than the lips, of low saturation and not reddish)
/// when they are at least a tenth of an opening at least 3 % of the mouth's width squared.
struct MouthLook {
    float open = 0;
    std::optional<Eigen::Vector3f> teeth;
    float lip_luminance = 0;  ///< the lips' median luminance (0..255)
};
MouthLook look_at_mouth(const Image& photo, const FaceLandmarks& landmarks);

/// The eyeball's patch, size x size RGB in the mapping of model::build_eye: where `iris` was
/// found, the eye of `photo` unwrapped around it (lids and highlights filled from the iris's
/// ring at the same radius and the sclera's median colour), else a generic brown eye.
Image eye_patch(int size, const Image& photo, const FaceLandmarks& landmarks, int eye,
                const Iris& iris);

/// The mouth's patch, size x size RGB in the layout of model::MouthPatch: the upper and lower
/// teeth (crowns between model::tooth_boundaries, gums, the biting edge), the tongue and the
/// cavity's walls darkening towards the back; `teeth` the crowns' colour (a generic ivory when
/// none).
Image mouth_patch(int size, const std::optional<Eigen::Vector3f>& teeth);

/// Paints `photo`'s teeth into the mouth's patch (an albedo, size x size) over the generic ones
/// where the photo shows them: each texel of a front face of `teeth` (a teeth part of
/// model::build_mouth, at `positions`, its vertices at the photo's end) seen through the
/// photo's camera takes the photo's colour (times `to_albedo`) where that pixel lies between the
/// inner lips and looks like a tooth (brighter than the lips, of low saturation, not reddish) or
/// like the dark inside (darker than 0.6 x the lips: the fitted teeth reach further there than
/// the person's).
void paint_photo_teeth(Image& patch, const model::PartMesh& teeth, const MatrixX3f& positions,
                       const Image& photo, const PhotoCamera& camera,
                       const FaceLandmarks& landmarks, const MouthLook& look,
                       const Eigen::Vector3f& to_albedo);

/// Adds the eyes (pair.options.eyes) and the mouth (pair.options.mouth) to pair.scene, which
/// make_textures has filled: cuts the eyes' openings from the skin's triangles (shaped at each
/// end by how open each photo's eye is), appends the parts' rows and records them in
/// scene.parts, paints their patches into the textures and albedos. A texture with no free
/// corner for the patches gets no parts (and a warning).
void add_face_parts(Resources& resources, PairResult& pair);

}  // namespace facetween::pipeline
