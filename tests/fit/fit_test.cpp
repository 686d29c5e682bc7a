// Tests of the fit module: synthetic round trips (known identity, expression and pose), joint
// fits of real photo pairs against the quality targets of the issue, and bad input.

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/export/overlay.hpp"
#include "facetween/fit/fit.hpp"
#include "facetween/io/image_io.hpp"
#include "facetween/landmarks/detector.hpp"
#include "facetween/model/face_model.hpp"
#include "synthetic.hpp"
#include "test_support.hpp"

namespace facetween::fit {
namespace {
namespace fs = std::filesystem;
using namespace synthetic;

TEST(Pose, AnglesRoundTrip) {
    for (const Pose p : {Pose{30, -10, 5}, Pose{-40, 20, -15}, Pose{0, 0, 0}, Pose{12, 3, -7}}) {
        const Pose q = pose_from_rotation(rotation_from_pose(p));
        EXPECT_NEAR(q.yaw_deg, p.yaw_deg, 1e-3);
        EXPECT_NEAR(q.pitch_deg, p.pitch_deg, 1e-3);
        EXPECT_NEAR(q.roll_deg, p.roll_deg, 1e-3);
    }
    // yaw > 0 turns the face (its +z) towards the camera's +x (image right).
    EXPECT_GT((rotation_from_pose({30, 0, 0}) * Eigen::Vector3f::UnitZ()).x(), 0.4f);
}

/// Rotation errors (degrees) of single-photo fits of `trials` synthetic photos.
struct PoseTrials {
    std::vector<double> angle;
    double mean_vertex_error = 0, mean_face_error = 0;
    double worst() const { return *std::max_element(angle.begin(), angle.end()); }
    double mean() const {
        double sum = 0;
        for (double a : angle)
            sum += a;
        return sum / double(angle.size());
    }
    int within(double degrees) const {
        return int(
            std::count_if(angle.begin(), angle.end(), [&](double a) { return a < degrees; }));
    }
};

PoseTrials run_pose_trials(const Fitter& f, unsigned seed, int trials, double noise_px) {
    std::mt19937 rng(seed);
    PoseTrials out;
    for (int trial = 0; trial < trials; ++trial) {
        const Synthetic s = make_synthetic(rng, random_identity(rng), noise_px);
        const JointFit fit = f.fit({s.input});
        EXPECT_EQ(fit.photos.size(), 1u);
        const PhotoFit& photo = fit.photos[0];
        out.angle.push_back(angle_between(photo.camera.rotation, s.camera.rotation));
        EXPECT_NEAR(photo.pose.roll_deg, s.pose.roll_deg, 3.0) << "trial " << trial;
        // The identity basis holds the face's size, which trades against the camera scale.
        EXPECT_NEAR(photo.camera.scale, s.camera.scale, 0.2 * s.camera.scale);
        EXPECT_EQ(photo.mesh.vertex_count(), s.truth.vertex_count());
        out.mean_vertex_error += mean_vertex_distance(photo.model_mesh.vertices, s.truth.vertices);
        out.mean_face_error +=
            mean_vertex_distance(sfm().model.instance({}, {}).vertices, s.truth.vertices);
        // Measured up to 0.0205 at the default prior, against 0.03 required of real photos.
        EXPECT_LT(photo.nme_model, 0.025) << "trial " << trial;
    }
    out.mean_vertex_error /= trials;
    out.mean_face_error /= trials;
    return out;
}

TEST(SyntheticFit, RecoversPoseAndShapeWithOnePixelNoise) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    // The identity prior's weight is the landmark noise's variance in model units (mm^2): for
    // these photos' 1 px at about 2.5 px per mm, (1 / 2.5)^2 = 0.16. (The default, 2, is set for
    // a detector's few pixels.)
    FitOptions options = fitter().options();
    options.identity_prior_weight = 0.16;
    const Fitter matched(sfm(), options);
    const int trials = 24;
    const PoseTrials t = run_pose_trials(matched, 7, trials, 1.0);
    std::printf(
        "synthetic, 1 px noise, prior 0.16: rotation error mean %.2f, worst %.2f deg, %d of %d "
        "within 3 deg; mean vertex error %.2f (mean face %.2f)\n",
        t.mean(), t.worst(), t.within(3.0), trials, t.mean_vertex_error, t.mean_face_error);
    // 66 orthographic landmarks with 1 px noise leave the face's depth (which trades against
    // pitch and yaw) uncertain: over 5 seeds of 12 trials the mean was 1.4-1.9 degrees and a
    // few trials in twenty 3-4 degrees off.
    EXPECT_LT(t.mean(), 2.0);
    EXPECT_GE(t.within(3.0), trials * 9 / 10);
    EXPECT_LT(t.worst(), 4.5);
    // 66 landmarks fix the identity only where they are (the jaw, brows, eyes, nose, mouth);
    // the rest of the face (forehead, cheeks, depth) is pulled towards the mean by the prior.
    // So the bound is relative: the fit must remove at least 40 % of the difference between
    // the mean face and the true one (measured: 51 %).
    EXPECT_LT(t.mean_vertex_error, 0.6 * t.mean_face_error);

    // With the default prior (a user's setting) the pose is nearly as good.
    const PoseTrials d = run_pose_trials(fitter(), 7, 12, 1.0);
    std::printf("synthetic, 1 px noise, default prior: rotation error mean %.2f, worst %.2f deg\n",
                d.mean(), d.worst());
    EXPECT_LT(d.mean(), 2.5);
    EXPECT_LT(d.worst(), 5.0);
    EXPECT_LT(d.mean_vertex_error, 0.67 * d.mean_face_error);
}

TEST(SyntheticFit, NoiseFreeLandmarksReprojectWithinHalfAPixel) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    std::mt19937 rng(11);
    for (int trial = 0; trial < 6; ++trial) {
        const Synthetic s = make_synthetic(rng, random_identity(rng), 0.0);
        const JointFit fit = fitter().fit({s.input});
        const PhotoFit& photo = fit.photos[0];
        std::printf(
            "noise-free trial %d: refined %.3f px, model only nme %.4f, rotation error %.2f deg\n",
            trial, photo.landmark_error_px, photo.nme_model,
            angle_between(photo.camera.rotation, s.camera.rotation));
        EXPECT_LT(photo.landmark_error_px, 0.5) << "trial " << trial;
        EXPECT_LT(photo.nme_model, 0.02) << "trial " << trial;
    }
}

TEST(SyntheticFit, JointFitSharesTheIdentityAndRecoversEachExpression) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    std::mt19937 rng(3);
    const Eigen::VectorXf alpha = random_identity(rng);
    const Synthetic a = make_synthetic(rng, alpha, 1.0), b = make_synthetic(rng, alpha, 1.0);
    const JointFit joint = fitter().fit({a.input, b.input});
    ASSERT_EQ(joint.photos.size(), 2u);
    EXPECT_EQ(joint.identity.size(), 63);
    // One identity: the two model meshes differ only by the expression blendshapes.
    const model::MorphableModel& m = sfm().model;
    const Mesh neutral_a = m.instance(joint.identity, {});
    const Mesh check_a = m.instance(joint.identity, joint.photos[0].expression);
    EXPECT_LT((check_a.vertices - joint.photos[0].model_mesh.vertices).cwiseAbs().maxCoeff(),
              1e-3f);
    EXPECT_LT((m.instance(joint.identity, joint.photos[1].expression).vertices -
               joint.photos[1].model_mesh.vertices)
                  .cwiseAbs()
                  .maxCoeff(),
              1e-3f);
    (void)neutral_a;
    // The shared identity explains a good part of the true one.
    const JointFit single = fitter().fit({a.input});
    const Mesh truth_neutral = m.instance(alpha, {});
    const double joint_error =
        mean_vertex_distance(m.instance(joint.identity, {}).vertices, truth_neutral.vertices);
    const double single_error =
        mean_vertex_distance(m.instance(single.identity, {}).vertices, truth_neutral.vertices);
    const double mean_error =
        mean_vertex_distance(m.instance({}, {}).vertices, truth_neutral.vertices);
    std::printf("identity error: joint %.2f, one photo %.2f, mean face %.2f\n", joint_error,
                single_error, mean_error);
    EXPECT_LT(joint_error, 0.67 * mean_error);
    for (int p = 0; p < 2; ++p) {
        const Synthetic& s = p == 0 ? a : b;
        EXPECT_LT(angle_between(joint.photos[std::size_t(p)].camera.rotation, s.camera.rotation),
                  3.0);
        EXPECT_LT(joint.photos[std::size_t(p)].nme, 0.005);
    }
}

TEST(SyntheticFit, RefinementKeepsTopologyAndMovesTheLandmarkVertices) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    std::mt19937 rng(5);
    Synthetic s = make_synthetic(rng, random_identity(rng), 0.5);
    // Nearly close the right eye, beyond what the model can: the upper lid 80 % of the way onto
    // the lower lid (fully closed lids make the triangles between them degenerate).
    const auto pts = s.input.landmarks.points;
    s.input.landmarks.points[ibug(38)] = 0.2f * pts[ibug(38)] + 0.8f * pts[ibug(42)];
    s.input.landmarks.points[ibug(39)] = 0.2f * pts[ibug(39)] + 0.8f * pts[ibug(41)];
    const JointFit fit = fitter().fit({s.input});
    const PhotoFit& photo = fit.photos[0];
    EXPECT_EQ(photo.mesh.vertex_count(), sfm().model.vertex_count());
    EXPECT_EQ(photo.mesh.triangles, sfm().model.triangles);
    EXPECT_EQ(photo.mesh.uvs, sfm().model.uvs);
    EXPECT_EQ(photo.mesh.normals.rows(), photo.mesh.vertex_count());
    EXPECT_GT(photo.nme_model, 2 * photo.nme);
    EXPECT_LT(photo.nme, 0.003);
    // No folds: no triangle facing the camera before refinement turns away after it in the
    // region around the eye.
    const Eigen::Vector3f view = photo.camera.rotation.row(2).transpose();
    int flipped = 0;
    for (Eigen::Index f = 0; f < photo.mesh.triangle_count(); ++f) {
        const auto normal = [&](const Mesh& mesh) {
            const Eigen::Vector3f a = mesh.vertices.row(mesh.triangles(f, 0)),
                                  b = mesh.vertices.row(mesh.triangles(f, 1)),
                                  c = mesh.vertices.row(mesh.triangles(f, 2));
            return (b - a).cross(c - a).dot(view);
        };
        const float before = normal(photo.model_mesh), after = normal(photo.mesh);
        // Triangles clearly facing the camera (not the grazing ones at the silhouette).
        const Eigen::Vector3f a = photo.model_mesh.vertices.row(photo.model_mesh.triangles(f, 0)),
                              b = photo.model_mesh.vertices.row(photo.model_mesh.triangles(f, 1)),
                              c = photo.model_mesh.vertices.row(photo.model_mesh.triangles(f, 2));
        if (before > 0.3f * (b - a).cross(c - a).norm())
            flipped += after < 0;
    }
    // Measured: 5 of 6736 (between the squeezed lids); a fold elsewhere would add many.
    std::printf("triangles turned away by the refinement: %d\n", flipped);
    EXPECT_LE(flipped, 8);
    // Turning refinement off gives the pure model instance.
    FitOptions options = fitter().options();
    options.refine = false;
    const JointFit plain = Fitter(sfm(), options).fit({s.input});
    EXPECT_EQ(plain.photos[0].mesh.vertices, plain.photos[0].model_mesh.vertices);
}

// ---------------------------------------------------------------------------------------------
// Real photos.

const landmarks::LandmarkDetector& detector() {
    static const landmarks::LandmarkDetector d;
    return d;
}

PhotoInput detect(const fs::path& path, Image* keep = nullptr) {
    const Image photo = io::load_image(path);
    const auto faces = detector().detect(photo);
    if (faces.empty())
        throw Error(ErrorKind::no_face, "no face in " + path.string());
    PhotoInput input;
    input.landmarks = faces.front().landmarks;
    input.image_width = photo.width;
    input.image_height = photo.height;
    if (keep)
        *keep = photo;
    return input;
}

class LondonPair : public ::testing::TestWithParam<const char*> {};

TEST_P(LondonPair, JointFitReachesTheNmeTargets) {
    const fs::path dir = test::faces_dir() / "pairs";
    const std::string id = GetParam();
    const fs::path neutral = dir / ("london_" + id + "_neutral.jpg"),
                   smile = dir / ("london_" + id + "_smile.jpg");
    FACETWEEN_REQUIRE_DATA(neutral);
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    const JointFit fit = fitter().fit({detect(neutral), detect(smile)});
    ASSERT_EQ(fit.photos.size(), 2u);
    for (const PhotoFit& photo : fit.photos) {
        std::printf(
            "london_%s: nme before refinement %.4f, after %.4f, %.2f px, yaw %.1f pitch %.1f roll "
            "%.1f, %d "
            "iterations\n",
            id.c_str(), photo.nme_model, photo.nme, photo.landmark_error_px, photo.pose.yaw_deg,
            photo.pose.pitch_deg, photo.pose.roll_deg, fit.iterations);
        EXPECT_LE(photo.nme_model, 0.03);
        EXPECT_LE(photo.nme, 0.012);
        EXPECT_EQ(photo.correspondences.landmark.size(), 66u);
        EXPECT_EQ(photo.mesh.vertex_count(), 3448);
    }
    std::printf("london_%s: happiness %.2f neutral, %.2f smile\n", id.c_str(),
                fit.photos[0].expression(3), fit.photos[1].expression(3));
    // The automatic camera (the default) keeps these portraits orthographic: the same fit.
    const JointFit automatic = Fitter(sfm()).fit({detect(neutral), detect(smile)});
    EXPECT_EQ(automatic.camera, CameraModel::orthographic);
    for (std::size_t i = 0; i < 2; ++i)
        EXPECT_NEAR(automatic.photos[i].nme_model, fit.photos[i].nme_model, 0.001);
}

TEST(RealPhotos, ThePinholeAgreesOnWhoIsCloseToThePhone) {
    // One person at about 30 and 45 cm from a phone: each photo fitted on its own.
    const fs::path dir = test::faces_dir() / "distance";
    FACETWEEN_REQUIRE_DATA(dir / "stim_zoom_30cm.jpg");
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    const PhotoInput near = detect(dir / "stim_zoom_30cm.jpg"),
                     far = detect(dir / "stim_zoom_45cm.jpg");
    const model::MorphableModel& m = sfm().model;
    double gap[2] = {0, 0};
    for (const CameraChoice camera : {CameraChoice::orthographic, CameraChoice::perspective}) {
        FitOptions options;
        options.camera = camera;
        const Fitter f(sfm(), options);
        const JointFit a = f.fit({near}), b = f.fit({far});
        const double d = mean_vertex_distance(m.instance(a.identity, {}).vertices,
                                              m.instance(b.identity, {}).vertices);
        gap[camera == CameraChoice::perspective] = d;
        std::printf("%s: the two identities %.2f mm apart (nme %.4f / %.4f)",
                    camera_choice_name(camera), d, a.photos[0].nme_model, b.photos[0].nme_model);
        if (camera == CameraChoice::perspective)
            std::printf(", pinholes at %.0f and %.0f mm, focal %.0f / %.0f px",
                        a.photos[0].camera.distance(), b.photos[0].camera.distance(),
                        a.photos[0].camera.focal_px(), b.photos[0].camera.focal_px());
        std::printf("\n");
        EXPECT_LT(a.photos[0].nme_model, 0.03);
        EXPECT_LT(b.photos[0].nme_model, 0.03);
    }
    EXPECT_LT(gap[1], gap[0]);
    // The automatic camera takes the pinhole for both (the fit puts them within 35 cm).
    const Fitter automatic(sfm());
    EXPECT_EQ(automatic.fit({near}).camera, CameraModel::perspective);
    EXPECT_EQ(automatic.fit({far}).camera, CameraModel::perspective);
}

INSTANTIATE_TEST_SUITE_P(Pairs, LondonPair,
                         ::testing::Values("001", "005", "006", "021", "025", "042"));

/// Mouth width (ibug 49 to 55) of a photo's pure model mesh, before the refinement moves the
/// mouth onto the landmarks.
float model_mouth_width(const PhotoFit& photo) {
    int left = -1, right = -1;
    for (std::size_t k = 0; k < photo.correspondences.landmark.size(); ++k) {
        if (photo.correspondences.landmark[k] == 48)
            left = photo.correspondences.vertex[k];
        if (photo.correspondences.landmark[k] == 54)
            right = photo.correspondences.vertex[k];
    }
    if (left < 0 || right < 0)
        return 0.0f;
    return (photo.model_mesh.vertices.row(left) - photo.model_mesh.vertices.row(right)).norm();
}

// The smiles are smiles in the model fit itself: the smile's model mouth is wider than the
// neutral's (both share the identity, so the widths compare directly). Known exception:
// london_042, whose smile the joint model fit does not take into the expression (widths 42.8 /
// 42.4); the refinement still puts its mouth on the landmarks. So 5 of the 6 pairs are required.
TEST(LondonPairs, SmilesWidenTheModelMouth) {
    const fs::path dir = test::faces_dir() / "pairs";
    FACETWEEN_REQUIRE_DATA(dir / "london_001_neutral.jpg");
    int wider = 0;
    for (const char* id : {"001", "005", "006", "021", "025", "042"}) {
        const JointFit fit =
            fitter().fit({detect(dir / (std::string("london_") + id + "_neutral.jpg")),
                          detect(dir / (std::string("london_") + id + "_smile.jpg"))});
        const float neutral = model_mouth_width(fit.photos[0]),
                    smile = model_mouth_width(fit.photos[1]);
        ASSERT_GT(neutral, 0.0f);
        std::printf("london_%s: model mouth width %.1f neutral, %.1f smile\n", id, neutral, smile);
        if (smile > neutral * 1.03f)
            ++wider;
    }
    EXPECT_GE(wider, 5);
}

/// Opening of an eye in the photo: mean distance of the projected upper and lower lid vertices,
/// over the eye's width.
double eye_opening(const PhotoFit& fit, const Mesh& mesh, std::array<int, 2> upper,
                   std::array<int, 2> lower, std::array<int, 2> corners) {
    const auto vertex_of = [&](int ibug_number) {
        const auto& c = fit.correspondences;
        for (std::size_t i = 0; i < c.landmark.size(); ++i)
            if (c.landmark[i] == ibug_number - 1)
                return c.vertex[i];
        return -1;
    };
    const auto at = [&](int ibug_number) {
        return fit.camera.project(mesh.vertices.row(vertex_of(ibug_number)).transpose())
            .head<2>()
            .eval();
    };
    const double width = (at(corners[0]) - at(corners[1])).norm();
    return 0.5 * ((at(upper[0]) - at(lower[0])).norm() + (at(upper[1]) - at(lower[1])).norm()) /
           width;
}

/// Grey shading of a mesh as the photo's camera sees it, with no photo pixels (for docs/): flat
/// Lambert shading, z-buffered, orthographic. The photo-pixel box `box` (x0, y0, x1, y1) is
/// scaled into the panel (px, py, pw, ph) of `image`. Returns the number of pixels drawn.
int shade_mesh(const Mesh& mesh, const PhotoCamera& camera, const Eigen::Vector4f& box,
               Image& image, int px, int py, int pw, int ph) {
    const float zoom = std::min(float(pw) / (box[2] - box[0]), float(ph) / (box[3] - box[1]));
    const float cx = 0.5f * (box[0] + box[2]), cy = 0.5f * (box[1] + box[3]);
    std::vector<float> depth(std::size_t(pw) * std::size_t(ph),
                             -std::numeric_limits<float>::infinity());
    const Eigen::Vector3f light = Eigen::Vector3f(-0.3f, 0.4f, 1.0f).normalized();
    int drawn = 0;
    for (Eigen::Index f = 0; f < mesh.triangle_count(); ++f) {
        Eigen::Vector3f p[3], q[3];
        for (int k = 0; k < 3; ++k) {
            q[k] = mesh.vertices.row(mesh.triangles(f, k)).transpose();
            const Eigen::Vector3f s = camera.project(q[k]);
            p[k] = {(s.x() - cx) * zoom + 0.5f * float(pw), (s.y() - cy) * zoom + 0.5f * float(ph),
                    s.z()};
        }
        const Eigen::Vector3f n = (camera.rotation * (q[1] - q[0]).cross(q[2] - q[0])).normalized();
        if (!(n.z() > 0))
            continue;
        const float shade = 0.12f + 0.88f * std::max(0.0f, n.dot(light));
        const float area = (p[1].x() - p[0].x()) * (p[2].y() - p[0].y()) -
                           (p[2].x() - p[0].x()) * (p[1].y() - p[0].y());
        if (std::abs(area) < 1e-9f)
            continue;
        const int xa = std::max(0, int(std::floor(std::min({p[0].x(), p[1].x(), p[2].x()})))),
                  xb = std::min(pw - 1, int(std::ceil(std::max({p[0].x(), p[1].x(), p[2].x()})))),
                  ya = std::max(0, int(std::floor(std::min({p[0].y(), p[1].y(), p[2].y()})))),
                  yb = std::min(ph - 1, int(std::ceil(std::max({p[0].y(), p[1].y(), p[2].y()}))));
        for (int y = ya; y <= yb; ++y)
            for (int x = xa; x <= xb; ++x) {
                const float sx = float(x) + 0.5f, sy = float(y) + 0.5f;
                const auto edge = [&](int i, int j) {
                    return ((p[j].x() - p[i].x()) * (sy - p[i].y()) -
                            (sx - p[i].x()) * (p[j].y() - p[i].y())) /
                           area;
                };
                const float w0 = edge(1, 2), w1 = edge(2, 0), w2 = edge(0, 1);
                if (w0 < 0 || w1 < 0 || w2 < 0)
                    continue;
                const float z = w0 * p[0].z() + w1 * p[1].z() + w2 * p[2].z();
                float& d = depth[std::size_t(y) * std::size_t(pw) + std::size_t(x)];
                if (z <= d)
                    continue;
                if (d == -std::numeric_limits<float>::infinity())
                    ++drawn;
                d = z;
                std::uint8_t* out = &image.pixels[(std::size_t(py + y) * std::size_t(image.width) +
                                                   std::size_t(px + x)) *
                                                  3];
                out[0] = std::uint8_t(std::lround(235 * shade));
                out[1] = std::uint8_t(std::lround(214 * shade));
                out[2] = std::uint8_t(std::lround(196 * shade));
            }
    }
    return drawn;
}

/// The photo-pixel box around the projected vertices of `correspondences` entries whose
/// landmark is in [first, last] (0-based ibug), grown by `margin` of its size.
Eigen::Vector4f landmark_box(const PhotoFit& fit, const Mesh& mesh, int first, int last,
                             float margin) {
    Eigen::Vector4f box(1e9f, 1e9f, -1e9f, -1e9f);
    for (std::size_t i = 0; i < fit.correspondences.landmark.size(); ++i) {
        const int l = fit.correspondences.landmark[i];
        if (l < first || l > last)
            continue;
        const Eigen::Vector3f p =
            fit.camera.project(mesh.vertices.row(fit.correspondences.vertex[i]).transpose());
        box = Eigen::Vector4f(std::min(box[0], p.x()), std::min(box[1], p.y()),
                              std::max(box[2], p.x()), std::max(box[3], p.y()));
    }
    const float mx = margin * (box[2] - box[0]), my = margin * (box[3] - box[1]);
    return {box[0] - mx, box[1] - my, box[2] + mx, box[3] + my};
}

/// Draws the outline of each eye (ibug 37-42, 43-48) through the mesh's landmark vertices into the
/// panel that shade_mesh(..., box, ..., px, py, pw, ph) drew.
void draw_eye_outlines(const PhotoFit& fit, const Mesh& mesh, const Eigen::Vector4f& box,
                       Image& image, int px, int py, int pw, int ph) {
    const float zoom = std::min(float(pw) / (box[2] - box[0]), float(ph) / (box[3] - box[1]));
    const float cx = 0.5f * (box[0] + box[2]), cy = 0.5f * (box[1] + box[3]);
    const auto at = [&](int ibug_number) -> Eigen::Vector2f {
        for (std::size_t i = 0; i < fit.correspondences.landmark.size(); ++i)
            if (fit.correspondences.landmark[i] == ibug_number - 1) {
                const Eigen::Vector3f s = fit.camera.project(
                    mesh.vertices.row(fit.correspondences.vertex[i]).transpose());
                return {(s.x() - cx) * zoom + 0.5f * float(pw),
                        (s.y() - cy) * zoom + 0.5f * float(ph)};
            }
        return {-1, -1};
    };
    for (int first : {37, 43})
        for (int k = 0; k < 6; ++k) {
            const Eigen::Vector2f a = at(first + k), b = at(first + (k + 1) % 6);
            const int steps = int(std::ceil((b - a).norm())) + 1;
            for (int i = 0; i <= steps; ++i) {
                const Eigen::Vector2f q = a + (b - a) * (float(i) / float(steps));
                for (int dy = -1; dy <= 1; ++dy)
                    for (int dx = -1; dx <= 1; ++dx) {
                        const int x = int(q.x()) + dx, y = int(q.y()) + dy;
                        if (x < 0 || y < 0 || x >= pw || y >= ph)
                            continue;
                        std::uint8_t* out =
                            &image.pixels[(std::size_t(py + y) * std::size_t(image.width) +
                                           std::size_t(px + x)) *
                                          3];
                        out[0] = 20, out[1] = 90, out[2] = 200;
                    }
            }
        }
}

TEST(RealPhotos, RefinementClosesTheEyelidsOfTheEyesClosedPair) {
    const fs::path dir = test::faces_dir() / "pairs";
    FACETWEEN_REQUIRE_DATA(dir / "webcam_A_eyes_closed.jpg");
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    Image closed_photo;
    const PhotoInput open = detect(dir / "webcam_A_eyes_open.jpg");
    const PhotoInput closed = detect(dir / "webcam_A_eyes_closed.jpg", &closed_photo);
    const JointFit fit = fitter().fit({open, closed});
    const PhotoFit& o = fit.photos[0];
    const PhotoFit& c = fit.photos[1];
    // ibug right eye: corners 37, 40, upper 38, 39, lower 42, 41; left eye: 43, 46, 44, 45, 48, 47.
    const double open_r = eye_opening(o, o.mesh, {38, 39}, {42, 41}, {37, 40});
    const double closed_r = eye_opening(c, c.mesh, {38, 39}, {42, 41}, {37, 40});
    const double closed_l = eye_opening(c, c.mesh, {44, 45}, {48, 47}, {43, 46});
    const double model_r = eye_opening(c, c.model_mesh, {38, 39}, {42, 41}, {37, 40});
    std::printf(
        "eye opening / width: open photo %.3f; closed photo %.3f (right), %.3f (left), model only "
        "%.3f\n",
        open_r, closed_r, closed_l, model_r);
    // dlib leaves a small gap between the lids of a closed eye; the refined lids follow it.
    EXPECT_GT(open_r, 0.3);
    EXPECT_LT(closed_r, 0.5 * open_r);
    EXPECT_LT(closed_l, 0.5 * open_r);
    EXPECT_GT(model_r, closed_r + 0.05) << "the blendshapes alone cannot close the eye";
    EXPECT_LE(c.nme, 0.012);
    const Image overlay = exporter::draw_fit_overlay(closed_photo, c, closed.landmarks);
    EXPECT_EQ(overlay.width, closed_photo.width);
    EXPECT_NE(overlay.pixels, closed_photo.pixels);
    if (const char* out = std::getenv("FACETWEEN_FIT_OVERLAY"); out && *out)
        io::save_image(out, overlay);

    // docs/images/fit_eyes_closed.png: the two refined meshes shaded without texture (no photo
    // pixels), whole face above, eyes below with the lid landmark vertices outlined in blue; open
    // eyes left, closed eyes right.
    const int pw = 420, ph = 460, eh = 170;
    Image shaded(2 * pw, ph + eh, 3, 255);
    for (int p = 0; p < 2; ++p) {
        const PhotoFit& photo = fit.photos[std::size_t(p)];
        Eigen::Vector4f face = landmark_box(photo, photo.mesh, 0, 67, 0.1f);
        face[1] -= 0.3f * (face[3] - face[1]);  // the forehead above the brows
        const Eigen::Vector4f eyes = landmark_box(photo, photo.mesh, 36, 47, 0.25f);
        const int face_pixels =
            shade_mesh(photo.mesh, photo.camera, face, shaded, p * pw, 0, pw, ph);
        const int eye_pixels =
            shade_mesh(photo.mesh, photo.camera, eyes, shaded, p * pw, ph, pw, eh);
        // The face fills most of its panel and the eye band all of its own.
        EXPECT_GT(face_pixels, pw * ph / 3);
        EXPECT_GT(eye_pixels, pw * eh * 9 / 10);
        draw_eye_outlines(photo, photo.mesh, eyes, shaded, p * pw, ph, pw, eh);
    }
    if (const char* out = std::getenv("FACETWEEN_FIT_RENDER"); out && *out)
        io::save_image(out, shaded);
}

// ---------------------------------------------------------------------------------------------
// Bad input.

PhotoInput valid_input() {
    std::mt19937 rng(1);
    return make_synthetic(rng, Eigen::VectorXf::Zero(63), 0.0).input;
}

template <typename F>
void expect_error(F&& body, ErrorKind kind, const std::string& needle) {
    try {
        body();
        ADD_FAILURE() << "no error (expected one mentioning '" << needle << "')";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), kind) << e.what();
        EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
}

TEST(PerFitOptions, IdentityPriorWeightTakesEffectOnOneFitter) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    std::mt19937 rng(5);
    const Synthetic a = make_synthetic(rng, random_identity(rng), 1.0);
    const Fitter& f = fitter();
    FitOptions loose = f.options(), stiff = f.options();
    loose.identity_prior_weight = 0.1;
    stiff.identity_prior_weight = 200.0;
    const JointFit first = f.fit({a.input}, loose);
    const JointFit second = f.fit({a.input}, stiff);
    const JointFit again = f.fit({a.input}, loose);
    // A heavier prior pulls the identity towards the mean face; the same options give the
    // same fit again (nothing of the previous call stays in the Fitter).
    EXPECT_LT(second.identity.norm(), 0.8f * first.identity.norm());
    EXPECT_GT((first.identity - second.identity).norm(), 0.1f);
    EXPECT_EQ(first.identity, again.identity);
    // fit(photos) keeps using the constructor's options.
    EXPECT_EQ(f.fit({a.input}).identity, f.fit({a.input}, f.options()).identity);
}

TEST(PerFitOptions, RefineCanBeTurnedOffPerFit) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    std::mt19937 rng(6);
    const Synthetic a = make_synthetic(rng, random_identity(rng), 1.0);
    const Fitter& f = fitter();
    ASSERT_TRUE(f.options().refine);
    FitOptions plain = f.options();
    plain.refine = false;
    const JointFit unrefined = f.fit({a.input}, plain);
    const JointFit refined = f.fit({a.input});
    EXPECT_EQ(unrefined.photos[0].mesh.vertices, unrefined.photos[0].model_mesh.vertices);
    EXPECT_NE(refined.photos[0].mesh.vertices, refined.photos[0].model_mesh.vertices);
    // The solve itself does not depend on the refinement.
    EXPECT_EQ(unrefined.photos[0].model_mesh.vertices, refined.photos[0].model_mesh.vertices);
    // A refinement the Fitter did not prepare, or other precomputed options, are refused.
    FitOptions no_refine = fitter().options();
    no_refine.refine = false;
    const Fitter bare(sfm(), no_refine);
    FitOptions want = no_refine;
    want.refine = true;
    expect_error([&] { bare.fit({a.input}, want); }, ErrorKind::usage, "refine");
    FitOptions radius = f.options();
    radius.refine_radius = 20;
    expect_error([&] { f.fit({a.input}, radius); }, ErrorKind::usage, "refine_radius");
    FitOptions spacing = f.options();
    spacing.handle_spacing = 1;
    expect_error([&] { f.fit({a.input}, spacing); }, ErrorKind::usage, "handle_spacing");
    FitOptions contour = f.options();
    contour.fit_contour = false;
    expect_error([&] { f.fit({a.input}, contour); }, ErrorKind::usage, "fit_contour");
    FitOptions bad = f.options();
    bad.tolerance = -1;
    expect_error([&] { f.fit({a.input}, bad); }, ErrorKind::usage, "tolerance");
}

TEST(BadInput, IsRejectedWithClearErrors) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    const Fitter& f = fitter();
    expect_error([&] { f.fit({}); }, ErrorKind::usage, "no photo");
    expect_error(
        [&] { make_photo_input(std::vector<Eigen::Vector2f>(67, Eigen::Vector2f(1, 2)), 10, 10); },
        ErrorKind::input, "got 67");
    PhotoInput nan = valid_input();
    nan.landmarks.points[12].x() = std::numeric_limits<float>::quiet_NaN();
    expect_error(
        [&] {
            f.fit({valid_input(), nan});
        },
        ErrorKind::input, "photo 2: landmark 13 is not a finite");
    PhotoInput inf = valid_input();
    inf.landmarks.points[0].y() = std::numeric_limits<float>::infinity();
    expect_error([&] { f.fit({inf}); }, ErrorKind::input, "landmark 1 is not a finite");
    PhotoInput line = valid_input();
    for (std::size_t i = 0; i < landmark_count; ++i)
        line.landmarks.points[i] = Eigen::Vector2f(100.0f + i, 200.0f + 2 * i);
    expect_error([&] { f.fit({line}); }, ErrorKind::input, "one line or one point");
    PhotoInput point = valid_input();
    for (auto& p : point.landmarks.points)
        p = Eigen::Vector2f(300, 300);
    expect_error([&] { f.fit({point}); }, ErrorKind::input, "one line or one point");
    PhotoInput outside = valid_input();
    outside.landmarks.points[30] = Eigen::Vector2f(5000, 100);
    expect_error([&] { f.fit({outside}); }, ErrorKind::input, "outside the 800 x 840 photo");
    PhotoInput no_size = valid_input();
    no_size.image_width = 0;
    expect_error([&] { f.fit({no_size}); }, ErrorKind::input, "not positive");
    FitOptions bad;
    bad.max_iterations = 0;
    expect_error([&] { Fitter(sfm(), bad); }, ErrorKind::usage, "max_iterations");
    bad = {};
    bad.refine_radius = -1;
    expect_error([&] { bad.validate(); }, ErrorKind::usage, "refine_radius");
    model::FaceModel broken = sfm();
    broken.landmarks.vertex[3] = 99999;
    expect_error([&] { Fitter(broken, FitOptions{}); }, ErrorKind::model, "landmark vertex 99999");
}

}  // namespace
}  // namespace facetween::fit
