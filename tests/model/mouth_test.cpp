// Closing the mouth slit of the SFM for drawing.

#include "facetween/model/mouth.hpp"

#include <set>

#include <Eigen/Geometry>

#include <gtest/gtest.h>

#include "facetween/model/face_model.hpp"
#include "test_support.hpp"

namespace facetween {
namespace {

TEST(MouthCap, ClosesTheSlitBetweenTheInnerLips) {
    FACETWEEN_REQUIRE_DATA(test::model_dir() / "sfm_shape_3448.bin");
    const model::FaceModel face = model::load_face_model(test::model_dir());
    const model::MorphableModel& m = face.model;
    const MatrixX3f mean = Eigen::Map<const MatrixX3f>(m.mean.data(), m.vertex_count(), 3);
    // The inner-lip landmarks (ibug 61-68) that the model maps to vertices.
    std::set<int> lip_vertices;
    for (std::size_t k = 0; k < face.landmarks.landmark.size(); ++k) {
        if (face.landmarks.landmark[k] >= 60)
            lip_vertices.insert(face.landmarks.vertex[k]);
    }
    ASSERT_FALSE(lip_vertices.empty());
    const std::optional<Eigen::Vector3f> centre = model::inner_lip_centre(face);
    ASSERT_TRUE(centre.has_value());
    const Eigen::Vector3f mouth = *centre;
    const MatrixX3i cap = model::mouth_cap(face);
    EXPECT_EQ(cap, model::hole_cap(mean, m.triangles, mouth));
    std::printf("mouth cap: %ld triangles\n", static_cast<long>(cap.rows()));
    ASSERT_GT(cap.rows(), 4);
    ASSERT_LT(cap.rows(), 200);
    // Every cap triangle faces the viewer (+z) and lies at the mouth.
    for (Eigen::Index f = 0; f < cap.rows(); ++f) {
        const Eigen::Vector3f a = mean.row(cap(f, 0)), b = mean.row(cap(f, 1)),
                              c = mean.row(cap(f, 2));
        EXPECT_GE((b - a).cross(c - a).z(), 0.0f) << f;
        EXPECT_LT(((a + b + c) / 3.0f - mouth).norm(), 40.0f) << f;
    }
    // The mapped inner-lip vertices are on the cap's border.
    std::set<int> cap_vertices(cap.data(), cap.data() + cap.size());
    int on_cap = 0;
    for (int v : lip_vertices)
        on_cap += cap_vertices.count(v) ? 1 : 0;
    EXPECT_GE(on_cap, int(lip_vertices.size()) / 2);
}

TEST(MouthCap, ClosedMeshHasNoHole) {
    // A tetrahedron has no boundary at all.
    MatrixX3f v(4, 3);
    v << 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1;
    MatrixX3i t(4, 3);
    t << 0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2;
    EXPECT_EQ(model::hole_cap(v, t, Eigen::Vector3f::Zero()).rows(), 0);
}

}  // namespace
}  // namespace facetween
