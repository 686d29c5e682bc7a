#include "facetween/render/framing.hpp"

#include <numbers>

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/render/options.hpp"
#include "test_meshes.hpp"

namespace facetween::render {
namespace {

Eigen::Vector3f transform(const Eigen::Matrix4f& m, const Eigen::Vector3f& p) {
    return (m * p.homogeneous()).head<3>();
}

TEST(Framing, CoversEveryVertexOfEverySet) {
    const Mesh a = test::random_mesh(500, 10, 1);
    MatrixX3f b = a.vertices;
    b.col(0).array() += 300.0f;
    const Framing framing = frame_meshes({&a.vertices, nullptr, &b});
    EXPECT_NEAR(framing.center.x(), 150.0f, 1.0f);
    for (const MatrixX3f* set : {&a.vertices, static_cast<const MatrixX3f*>(&b)}) {
        for (Eigen::Index i = 0; i < set->rows(); ++i) {
            EXPECT_LT((set->row(i).transpose() - framing.center).norm(), framing.radius);
        }
    }
    // The margin is 5%, so the farthest vertex is just inside.
    const float farthest = (b.rowwise() - framing.center.transpose()).rowwise().norm().maxCoeff();
    EXPECT_NEAR(framing.radius, 1.05f * farthest, 1e-3f);
}

TEST(Framing, RefusesNothingToFrameAndNonFiniteVertices) {
    EXPECT_THROW(frame_meshes({}), Error);
    const MatrixX3f empty(0, 3);
    EXPECT_THROW(frame_meshes({&empty, nullptr}), Error);
    MatrixX3f bad = MatrixX3f::Zero(3, 3);
    bad(1, 2) = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(frame_meshes({&bad}), Error);
    const MatrixX3f point = MatrixX3f::Ones(1, 3);
    EXPECT_EQ(frame_meshes({&point}).radius, 1.0f);
}

TEST(Framing, FrontViewKeepsModelAxesAndSideViewLooksFromPlusX) {
    const Framing framing{Eigen::Vector3f(10, 20, 30), 50.0f};
    const Eigen::Matrix4f front = view_from_model(front_view, framing);
    EXPECT_TRUE(transform(front, framing.center).isZero(1e-5f));
    EXPECT_TRUE(transform(front, Eigen::Vector3f(11, 22, 33)).isApprox(Eigen::Vector3f(1, 2, 3)));
    // At yaw 60 the camera sits towards +x: a point on the +x side of the center comes closer.
    const Eigen::Matrix4f side = view_from_model(side_view, framing);
    const Eigen::Vector3f right = transform(side, framing.center + Eigen::Vector3f(1, 0, 0));
    EXPECT_NEAR(right.z(), std::sin(60.0 * std::numbers::pi / 180), 1e-5);
    // Positive pitch looks down from above: a point above the center comes closer.
    const Eigen::Matrix4f above = view_from_model(View{0, 30}, framing);
    EXPECT_GT(transform(above, framing.center + Eigen::Vector3f(0, 1, 0)).z(), 0.4f);
}

TEST(Framing, ProjectionShowsTheRadiusOnTheShorterSide) {
    const Framing framing{Eigen::Vector3f::Zero(), 2.0f};
    const Eigen::Matrix4f wide = clip_from_view(framing, 200, 100);
    EXPECT_NEAR((wide * Eigen::Vector4f(0, 2, 0, 1)).y(), 1.0f, 1e-6f);
    EXPECT_NEAR((wide * Eigen::Vector4f(4, 0, 0, 1)).x(), 1.0f, 1e-6f);
    EXPECT_NEAR((wide * Eigen::Vector4f(0, 0, 2, 1)).z(), -1.0f, 1e-6f);  // closest: near plane
    const Eigen::Matrix4f flipped = clip_from_view(framing, 100, 200, true);
    EXPECT_NEAR((flipped * Eigen::Vector4f(2, 0, 0, 1)).x(), 1.0f, 1e-6f);
    EXPECT_NEAR((flipped * Eigen::Vector4f(0, 4, 0, 1)).y(), -1.0f, 1e-6f);
    EXPECT_THROW(clip_from_view(framing, 0, 10), Error);
    EXPECT_THROW(clip_from_view(Framing{Eigen::Vector3f::Zero(), 0.0f}, 10, 10), Error);
}

TEST(RenderOptions, ValidateNamesTheBadField) {
    EXPECT_NO_THROW(RenderOptions{}.validate());
    const auto expect_usage = [](const RenderOptions& o, const char* word) {
        try {
            o.validate();
            ADD_FAILURE() << "accepted options with a bad " << word;
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::usage);
            EXPECT_NE(std::string(e.what()).find(word), std::string::npos) << e.what();
        }
    };
    RenderOptions o;
    o.width = 0;
    expect_usage(o, "size");
    o = {};
    o.height = 9000;
    expect_usage(o, "size");
    o = {};
    o.light_direction.setZero();
    expect_usage(o, "light");
    o = {};
    o.ambient = -0.1f;
    expect_usage(o, "ambient");
    o = {};
    o.specular = std::numeric_limits<float>::infinity();
    expect_usage(o, "specular");
    o = {};
    o.shininess = 0;
    expect_usage(o, "shininess");
    o = {};
    o.background[2] = 1.5f;
    expect_usage(o, "background");
    o = {};
    o.samples = 0;
    expect_usage(o, "samples");
}

}  // namespace
}  // namespace facetween::render
