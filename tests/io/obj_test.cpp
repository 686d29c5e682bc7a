#include "facetween/io/obj.hpp"

#include <cmath>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"
#include "test_meshes.hpp"
#include "test_support.hpp"

namespace facetween::io {
namespace {
namespace fs = std::filesystem;
using test::TempDir;

/// A bumpy n x n grid with uvs (image convention) and unit normals; 2 (n-1)^2 triangles.
Mesh grid_mesh(int n) {
    Mesh mesh;
    mesh.vertices.resize(n * n, 3);
    mesh.uvs.resize(n * n, 2);
    mesh.normals.resize(n * n, 3);
    for (int y = 0; y < n; ++y) {
        for (int x = 0; x < n; ++x) {
            const int i = y * n + x;
            const float u = x / float(n - 1), v = y / float(n - 1);
            mesh.vertices.row(i) << 100.0f * u - 50.0f, 50.0f - 100.0f * v,
                10.0f * std::sin(7.0f * u) * std::cos(5.0f * v);
            mesh.uvs.row(i) << u, v;
            mesh.normals.row(i) =
                Eigen::Vector3f(std::sin(3.0f * u), std::cos(2.0f * v), 1.0f).normalized();
        }
    }
    mesh.triangles = test::grid_triangles(n);
    return mesh;
}

/// Runs `body`, expects Error(input) whose message contains `where`.
template <typename Body>
void expect_input_error(Body&& body, const std::string& where) {
    try {
        body();
        ADD_FAILURE() << "no error, expected one at " << where;
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::input) << e.what();
        EXPECT_NE(std::string(e.what()).find(where), std::string::npos)
            << "message '" << e.what() << "' does not name " << where;
    }
}

TEST(Obj, RoundTripKeepsEverything) {
    TempDir dir;
    const Mesh mesh = grid_mesh(21);
    write_obj(dir / "face.obj", mesh, "textures/face.png");
    ASSERT_TRUE(fs::exists(dir / "face.mtl"));
    const std::string mtl = test::read_bytes(dir / "face.mtl");
    EXPECT_NE(mtl.find("newmtl face"), std::string::npos);
    EXPECT_NE(mtl.find("map_Kd textures/face.png"), std::string::npos);
    const std::string obj = test::read_bytes(dir / "face.obj");
    EXPECT_NE(obj.find("mtllib face.mtl"), std::string::npos);
    EXPECT_NE(obj.find("usemtl face"), std::string::npos);

    const Mesh back = read_obj(dir / "face.obj");
    ASSERT_EQ(back.vertex_count(), mesh.vertex_count());
    ASSERT_EQ(back.triangle_count(), mesh.triangle_count());
    EXPECT_EQ(back.triangles, mesh.triangles);
    EXPECT_EQ(back.vertices, mesh.vertices);  // shortest round-trip printing: exact
    ASSERT_EQ(back.uvs.rows(), mesh.uvs.rows());
    EXPECT_LT((back.uvs - mesh.uvs).cwiseAbs().maxCoeff(), 1e-6f);  // 1 - (1 - v) within an ulp
    EXPECT_EQ(back.normals, mesh.normals);
}

TEST(Obj, StoresTextureCoordinatesBottomUp) {
    Mesh mesh;
    mesh.vertices.resize(3, 3);
    mesh.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0;
    mesh.triangles.resize(1, 3);
    mesh.triangles << 0, 1, 2;
    mesh.uvs.resize(3, 2);
    mesh.uvs << 0.25f, 0.0f, 0.5f, 0.75f, 1.0f, 1.0f;  // v = 0: top row of the texture
    const std::string text = format_obj(mesh);
    EXPECT_NE(text.find("vt 0.25 1\n"), std::string::npos) << text;
    EXPECT_NE(text.find("vt 0.5 0.25\n"), std::string::npos) << text;
    EXPECT_NE(text.find("vt 1 0\n"), std::string::npos) << text;
    EXPECT_NE(text.find("f 1/1 2/2 3/3\n"), std::string::npos) << text;
    EXPECT_EQ(text.find("mtllib"), std::string::npos);
}

TEST(Obj, WithoutUvsOrNormalsWritesPlainFaces) {
    TempDir dir;
    Mesh mesh = grid_mesh(4);
    mesh.uvs.resize(0, 2);
    write_obj(dir / "n.obj", mesh);
    EXPECT_EQ(test::read_bytes(dir / "n.mtl").find("map_Kd"), std::string::npos);
    EXPECT_NE(test::read_bytes(dir / "n.obj").find("f 1//1 5//5 2//2\n"), std::string::npos);
    Mesh back = read_obj(dir / "n.obj");
    EXPECT_EQ(back.uvs.rows(), 0);
    EXPECT_EQ(back.normals, mesh.normals);

    mesh.normals.resize(0, 3);
    write_obj(dir / "p.obj", mesh);
    EXPECT_NE(test::read_bytes(dir / "p.obj").find("f 1 5 2\n"), std::string::npos);
    back = read_obj(dir / "p.obj");
    EXPECT_EQ(back.normals.rows(), 0);
    EXPECT_EQ(back.triangles, mesh.triangles);
}

TEST(Obj, ReadsPlainFilesPolygonsAndRelativeIndices) {
    const Mesh mesh = parse_obj(
        "# a unit square as one quad, then a triangle by relative indices\n"
        "o square\r\n"
        "v 0 0 0\nv 1 0 0\nv 1 1 0 1.0\nv 0 1 0 0.5 0.5 0.5\n"
        "g group\ns off\nusemtl m\n"
        "f 1 2 3 4\n"
        "v +2 0 -0\n"
        "f -4 -1 -3  # trailing comment\n",
        "square.obj");
    ASSERT_EQ(mesh.vertex_count(), 5);
    ASSERT_EQ(mesh.triangle_count(), 3);
    EXPECT_EQ(mesh.triangles.row(0), Eigen::RowVector3i(0, 1, 2));
    EXPECT_EQ(mesh.triangles.row(1), Eigen::RowVector3i(0, 2, 3));
    EXPECT_EQ(mesh.triangles.row(2), Eigen::RowVector3i(1, 4, 2));
    EXPECT_EQ(mesh.vertices(4, 0), 2.0f);
    EXPECT_EQ(mesh.uvs.rows(), 0);
}

TEST(Obj, MalformedContentNamesFileAndLine) {
    const std::string head = "v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvn 0 0 1\n";  // lines 1-6
    expect_input_error([&] { parse_obj(head + "f 1 2\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 1 2 4\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 0 1 2\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 1 2 -4\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 1 2 x\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 1/3 2/1 3/1\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 1//2 2//1 3//1\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 1/ 2/ 3/\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "f 1/1 2/2 3\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "\n\nv 1 2\n", "bad.obj"); }, "bad.obj:9");
    expect_input_error([&] { parse_obj(head + "v 1 2 nan\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "v 1 2 1e99\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "v 1 2 3z\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "vt\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "vn 1 2\n", "bad.obj"); }, "bad.obj:7");
    expect_input_error([&] { parse_obj(head + "curv 0 1 2\n", "bad.obj"); }, "bad.obj:7");
    // A vertex with two different texture coordinates (a seam) is refused, at the second use.
    expect_input_error([&] { parse_obj(head + "f 1/1 2/2 3/1\nf 1/2 2/2 3/1\n", "bad.obj"); },
                       "bad.obj:8");
    expect_input_error([&] { parse_obj("# nothing\n", "empty.obj"); }, "empty.obj");
    expect_input_error([&] { parse_obj("", "empty.obj"); }, "empty.obj");
}

TEST(Obj, EveryTruncatedPrefixIsReadOrRefusedCleanly) {
    const std::string text = format_obj(grid_mesh(3), "m.mtl");
    int parsed = 0;
    for (std::size_t n = 0; n <= text.size(); ++n) {
        try {
            const Mesh mesh = parse_obj(std::string_view(text).substr(0, n), "cut.obj");
            EXPECT_GT(mesh.vertex_count(), 0);
            ++parsed;
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::input) << e.what();
        }
    }
    EXPECT_GT(parsed, 0);
}

TEST(Obj, MissingFileIsInputErrorAndUnwritableIsOutputError) {
    TempDir dir;
    expect_input_error([&] { read_obj(dir / "none.obj"); }, "none.obj");
    try {
        write_obj(dir / "no" / "such" / "folder.obj", grid_mesh(3));
        ADD_FAILURE() << "expected Error(output)";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::output);
        EXPECT_NE(std::string(e.what()).find("folder."), std::string::npos) << e.what();
    }
    for (const auto& entry : fs::directory_iterator(dir.path()))
        ADD_FAILURE() << "left behind: " << entry.path();
}

TEST(Obj, InconsistentMeshIsRefused) {
    Mesh mesh = grid_mesh(3);
    mesh.triangles(0, 0) = 9;
    EXPECT_THROW(format_obj(mesh), Error);
    mesh = grid_mesh(3);
    mesh.uvs.conservativeResize(4, 2);
    EXPECT_THROW(format_obj(mesh), Error);
}

TEST(Obj, ReadsTheSfmReferenceMesh) {
    const fs::path path = test::model_dir() / "sfm_reference.obj";
    FACETWEEN_REQUIRE_DATA(path);
    const Mesh mesh = read_obj(path);
    EXPECT_EQ(mesh.vertex_count(), 845);  // the low-resolution SFM reference (see SOURCE.md)
    EXPECT_EQ(mesh.triangle_count(), 1610);
    EXPECT_EQ(mesh.uvs.rows(), 0);
    EXPECT_GE(mesh.triangles.minCoeff(), 0);
    EXPECT_LT(mesh.triangles.maxCoeff(), 845);

    TempDir dir;
    write_obj(dir / "sfm.obj", mesh);
    const Mesh back = read_obj(dir / "sfm.obj");
    EXPECT_EQ(back.vertices, mesh.vertices);
    EXPECT_EQ(back.triangles, mesh.triangles);
}

}  // namespace
}  // namespace facetween::io
