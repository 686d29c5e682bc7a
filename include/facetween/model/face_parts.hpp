#pragma once
// The parts of a face that the Surrey model lacks: eyeballs behind openings in the lids, and a
// mouth cavity with teeth and a tongue behind the lips (paper: Discussion, "models for
// eyeballs, teeth, tongue ... are important for achieving complete animated faces"). Each part
// is a mesh with its vertices at both ends of a morph, placed from the fitted end meshes, so the
// morph interpolates it linearly with the skin: the frames, the GLB's morph target and the OBJ
// sequence all carry it.

#include <array>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/model/face_model.hpp"

namespace facetween::model {

/// One eye on the model's topology. lids: the vertices of ibug 37-42 (the right eye) or 43-48
/// (the left), in ibug order: outer or inner corner, two upper-lid points, the other corner, two
/// lower-lid points. loop: the vertices around the opening cut inside the lids (ordered); s and
/// upper: per loop vertex, where it lies along the corner-to-corner line (0 at ibug 37 / 43, 1
/// at 40 / 46, on the mean shape) and whether it belongs to the upper lid. removed: the model
/// triangles inside the lids, which the drawn face leaves out.
struct EyeLayout {
    std::array<int, 6> lids{};
    std::vector<int> loop;
    std::vector<float> s;
    std::vector<bool> upper;
    std::vector<int> removed;
};

/// The mouth on the model's topology: loop, the slit's boundary between the inner lips
/// (ordered, counter-clockwise seen from +z), upper: per loop vertex whether it lies on the
/// upper lip (the run from the left corner back to the right one); the vertices of the mouth
/// corners (ibug 49, 55), the inner lips' middles (63, 67) and the chin (9).
struct MouthLayout {
    std::vector<int> loop;
    std::vector<bool> upper;
    int corner_right = -1, corner_left = -1, upper_lip = -1, lower_lip = -1, chin = -1;
};

/// Where the parts attach, found once per model.
struct PartsLayout {
    std::array<EyeLayout, 2> eyes;  ///< right (ibug 37-42), left (43-48)
    MouthLayout mouth;
};

/// The layout of `face`: the openings are cut on the mean shape (the model triangles whose
/// centroid lies inside the lids' polygon, seen from +z). Throws Error(model) when the landmark
/// mapping lacks an eye, mouth or chin point or the model has no mouth slit.
PartsLayout parts_layout(const FaceModel& face);

/// A part's mesh: vertices at both ends (model units), triangles (counter-clockwise seen from
/// outside), and uvs in the part's own patch of the texture, [0, 1]^2, image convention;
/// skin_uv: per vertex, the skin vertex whose uv (in the face's map) it takes instead, or -1.
struct PartMesh {
    std::string name;
    MatrixX3f a, b;
    MatrixX3i triangles;
    MatrixX2f uvs;
    std::vector<int> skin_uv;
};

/// What the photos say about one eye at each end: gaze, a unit vector in model space (+z looks
/// straight ahead); nothing known is (0, 0, 1).
struct EyeInput {
    std::array<Eigen::Vector3f, 2> gaze{Eigen::Vector3f::UnitZ(), Eigen::Vector3f::UnitZ()};
};

/// The eye's ball radius in model units (millimetres): 12, a human eye's.
inline constexpr float eyeball_radius = 12.0f;
/// The iris radius on the eyeball, model units.
inline constexpr float iris_radius = 5.9f;
/// The eyeball's patch maps polar angle theta from the gaze axis to a radius
/// 0.5 * theta / eyeball_patch_angle around the patch centre (radians).
inline constexpr float eyeball_patch_angle = 2.0944f;  // 120 degrees

/// How open an eye is in a mesh, from its lid vertices: the eye aspect ratio (the two lid
/// distances over twice the corner distance, seen from +z) mapped to 0 (closed, 0.17 or less) ..
/// 1 (open, 0.25 or more).
float eye_openness(const EyeLayout& eye, const MatrixX3f& vertices);

/// The eyeball's centre for one eye of a morph from `a` to `b`: between the lids, pushed back
/// until no vertex of the drawn skin (`triangles`, the eyes' openings cut) comes within 0.3 of
/// the ball at any of 11 steps of t.
Eigen::Vector3f eyeball_centre(const EyeLayout& eye, const MatrixX3f& a, const MatrixX3f& b,
                               const MatrixX3i& triangles);

/// The lids' opening shaped at one end: the loop's vertices of `vertices` moved onto smooth
/// curves through the lid points, narrowed to their middle line by openness (0 closes the
/// opening). Changes only the loop's rows.
void shape_opening(const EyeLayout& eye, float openness, MatrixX3f& vertices);

/// The eyeball "eye_SIDE" (a sphere of eyeball_radius, open at the back beyond
/// eyeball_patch_angle, turned to each end's gaze, its front at the patch centre) and the lids'
/// inner margin "lids_SIDE" (a funnel from the opening, at the already shaped loop of `a` and
/// `b`, into the ball, in the skin's colours at the lids' edge: no gap shows beside the ball).
std::array<PartMesh, 2> build_eye(const EyeLayout& eye, const Eigen::Vector3f& centre,
                                  const EyeInput& input, const MatrixX3f& a, const MatrixX3f& b,
                                  const std::string& side);

/// The lips' opening shaped at one end: each loop vertex of `vertices` moved towards the middle
/// between it and the other lip at the same x, fully at openness 0 (the lips meet: a photo
/// whose lips are closed shows no teeth through the fit's slit), not at all at 1.
void shape_mouth_opening(const MouthLayout& mouth, float openness, MatrixX3f& vertices);

/// Where the mouth's part patch keeps each piece, in [0, 1]^2 of the patch (left, top, width,
/// height): the upper teeth, the lower teeth, the tongue and the cavity's walls.
struct MouthPatch {
    static constexpr Rect upper_teeth{0.0f, 0.0f, 1.0f, 0.25f};
    static constexpr Rect lower_teeth{0.0f, 0.25f, 1.0f, 0.25f};
    static constexpr Rect tongue{0.0f, 0.5f, 0.5f, 0.5f};
    static constexpr Rect cavity{0.5f, 0.5f, 0.5f, 0.5f};
};

/// The teeth along the arch: the fraction of the arch's length (0 at the right end, 1 at the
/// left) where each tooth ends, for the patch painter; upper or lower arch.
std::vector<float> tooth_boundaries(bool upper);

/// The mouth's interior, placed from the lips of `neutral` (the identity's shape without
/// expression): "mouth", the cavity from the lips' opening (the loop of `a` and `b`) back to a
/// dark wall, its upper half fixed to the head and its lower half turned with the jaw;
/// "teeth_upper", fixed to the head; "teeth_lower" and "tongue", turned with the jaw (its angle
/// at each end from the chin against `neutral`, about a hinge behind the cheeks).
std::vector<PartMesh> build_mouth(const MouthLayout& mouth, const MatrixX3f& neutral,
                                  const MatrixX3f& a, const MatrixX3f& b);

}  // namespace facetween::model
