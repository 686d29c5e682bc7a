// Tests of the model module: the SFM files load with the documented sizes, instances follow the
// formula, and every loader rejects corrupt input (truncation at many lengths, bad versions, huge
// counts, bad indices) with Error(model) naming the file.

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"
#include "facetween/model/face_model.hpp"
#include "test_support.hpp"

namespace facetween::model {
namespace {
namespace fs = std::filesystem;
using test::model_dir;

std::vector<std::uint8_t> bytes_of(const fs::path& path) {
    const std::string s = test::read_bytes(path);
    return {s.begin(), s.end()};
}

/// Expects `body` to throw Error(model) whose message contains `needle`.
template <typename F>
void expect_model_error(F&& body, const std::string& needle) {
    try {
        body();
        ADD_FAILURE() << "no error thrown (expected one mentioning '" << needle << "')";
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::model) << e.what();
        EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
}

const FaceModel& sfm() {
    static const FaceModel model = load_face_model(model_dir());
    return model;
}

TEST(FaceModel, LoadsTheSfmWithItsDocumentedSizes) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const FaceModel& face = sfm();
    const MorphableModel& m = face.model;
    EXPECT_EQ(m.vertex_count(), 3448);
    EXPECT_EQ(m.identity_count(), 63);
    EXPECT_EQ(m.expression_count(), 6);
    EXPECT_EQ(m.basis.rows(), 3 * 3448);
    EXPECT_EQ(m.triangles.rows(), 6736);
    EXPECT_EQ(m.uvs.rows(), 3448);
    ASSERT_EQ(m.blendshape_names.size(), 6u);
    EXPECT_EQ(m.blendshape_names[0], "anger");
    EXPECT_EQ(m.blendshape_names[5], "surprise");
    EXPECT_TRUE((m.eigenvalues.array() > 0).all());
    // Orthonormal basis columns, as stored.
    const Eigen::MatrixXf gram = m.basis.transpose() * m.basis;
    EXPECT_LT((gram - Eigen::MatrixXf::Identity(63, 63)).cwiseAbs().maxCoeff(), 1e-3f);
    EXPECT_GE(m.uvs.minCoeff(), 0.0f);
    EXPECT_LE(m.uvs.maxCoeff(), 1.0f);

    EXPECT_EQ(face.landmarks.landmark.size(), 50u);
    EXPECT_EQ(face.landmarks.vertex.size(), 50u);
    EXPECT_EQ(face.landmarks.landmark.front(), 8);  // ibug 9, the chin
    EXPECT_EQ(face.landmarks.vertex.front(), 33);
    EXPECT_EQ(face.landmarks.contour_right, (std::vector<int>{0, 1, 2, 3, 4, 5, 6, 7}));
    EXPECT_EQ(face.landmarks.contour_left, (std::vector<int>{9, 10, 11, 12, 13, 14, 15, 16}));
    EXPECT_EQ(face.contour.right.size(), 17u);
    EXPECT_EQ(face.contour.left.front(), 795);
    ASSERT_EQ(face.edges.adjacent_faces.size(), 10184u);
    // Edges inside the mesh have two faces, boundary edges one (-1 for the other).
    int boundary = 0;
    for (const auto& f : face.edges.adjacent_faces) {
        EXPECT_GE(std::max(f[0], f[1]), 0);
        EXPECT_LT(std::max(f[0], f[1]), 6736);
        boundary += (f[0] < 0 || f[1] < 0);
    }
    EXPECT_GT(boundary, 0);
    // Each edge's vertices belong to its faces.
    for (std::size_t e = 0; e < face.edges.adjacent_faces.size(); e += 97) {
        for (int f : face.edges.adjacent_faces[e]) {
            if (f < 0)
                continue;
            for (int v : face.edges.adjacent_vertices[e]) {
                const auto row = m.triangles.row(f);
                EXPECT_TRUE(row(0) == v || row(1) == v || row(2) == v) << "edge " << e;
            }
        }
    }
}

TEST(FaceModel, TrianglesFaceOutwardsAndTheFaceLooksAlongZ) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const Mesh mean = sfm().model.instance({}, {});
    ASSERT_EQ(mean.normals.rows(), 3448);
    const int nose_tip = 114, chin = 33, right_eye_outer = 177, left_eye_outer = 610;
    EXPECT_GT(mean.normals(nose_tip, 2), 0.5f) << "normals point out of the face, towards +z";
    EXPECT_GT(mean.vertices(nose_tip, 2), mean.vertices(right_eye_outer, 2));
    EXPECT_LT(mean.vertices(chin, 1), mean.vertices(nose_tip, 1)) << "y up";
    // The subject's right eye is on the -x side (image left of a frontal photo).
    EXPECT_LT(mean.vertices(right_eye_outer, 0), mean.vertices(left_eye_outer, 0));
    // Unit normals.
    EXPECT_NEAR(mean.normals.rowwise().norm().minCoeff(), 1.0f, 1e-4f);
}

TEST(MorphableModel, InstanceIsMeanPlusScaledBasisPlusBlendshapes) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const MorphableModel& m = sfm().model;
    Eigen::VectorXf alpha = Eigen::VectorXf::Zero(63);
    alpha(0) = 1.5f;
    alpha(10) = -2.0f;
    Eigen::VectorXf psi = Eigen::VectorXf::Zero(6);
    psi(3) = 0.7f;
    const Mesh mesh = m.instance(alpha, psi);
    const Eigen::VectorXf expected =
        m.mean + m.basis.col(0) * (std::sqrt(m.eigenvalues(0)) * 1.5f) +
        m.basis.col(10) * (std::sqrt(m.eigenvalues(10)) * -2.0f) + m.blendshapes.col(3) * 0.7f;
    for (Eigen::Index v = 0; v < m.vertex_count(); v += 37)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(mesh.vertices(v, c), expected(3 * v + c), 1e-3f);
    EXPECT_EQ(mesh.triangles, m.triangles);
    EXPECT_EQ(mesh.uvs, m.uvs);
    // Short coefficient vectors count as zeros; too long ones and NaN are errors.
    const Mesh first = m.instance(alpha.head(1), {});
    EXPECT_NEAR(first.vertices(5, 0),
                m.mean(15) + m.basis(15, 0) * std::sqrt(m.eigenvalues(0)) * 1.5f, 1e-3f);
    EXPECT_THROW(m.instance(Eigen::VectorXf::Zero(64), {}), Error);
    Eigen::VectorXf bad = psi;
    bad(1) = std::numeric_limits<float>::quiet_NaN();
    EXPECT_THROW(m.instance(alpha, bad), Error);
}

TEST(MorphableModelFile, EveryTruncationIsRejected) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const std::vector<std::uint8_t> full = bytes_of(model_dir() / "sfm_shape_3448.bin");
    ASSERT_EQ(full.size(), 2784392u);
    EXPECT_NO_THROW(parse_morphable_model(full, "full.bin"));
    std::vector<std::size_t> lengths;
    for (std::size_t n = 0; n < 64; ++n)
        lengths.push_back(n);  // inside the headers
    for (std::size_t n = 64; n < full.size(); n += 9973)
        lengths.push_back(n);
    // Around each field boundary.
    for (std::size_t boundary : {4u + 8u + 41376u, 4u + 8u + 41376u + 8u + 2606688u,
                                 2784392u - 55176u - 8u, 2784392u - 55176u, 2784392u - 1u})
        for (std::size_t d = 0; d < 12; ++d)
            lengths.push_back(boundary - 6 + d);
    for (std::size_t n : lengths) {
        if (n >= full.size())
            continue;
        expect_model_error([&] { parse_morphable_model(std::span(full.data(), n), "cut.bin"); },
                           "cut.bin");
    }
}

void put_u32(std::vector<std::uint8_t>& bytes, std::size_t at, std::uint32_t value) {
    std::memcpy(bytes.data() + at, &value, 4);
}

TEST(MorphableModelFile, RejectsUnknownVersionsHugeCountsAndBadValues) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    const std::vector<std::uint8_t> full = bytes_of(model_dir() / "sfm_shape_3448.bin");
    for (std::uint32_t version : {0u, 2u, 4u, 99u}) {
        std::vector<std::uint8_t> b = full;
        put_u32(b, 0, version);
        expect_model_error([&] { parse_morphable_model(b, "v.bin"); }, "version");
    }
    {  // mean declared with 2^31-1 rows: rejected before any allocation.
        std::vector<std::uint8_t> b = full;
        put_u32(b, 4, 0x7fffffffu);
        expect_model_error([&] { parse_morphable_model(b, "huge.bin"); }, "shape.mean");
    }
    {  // negative size
        std::vector<std::uint8_t> b = full;
        put_u32(b, 8, 0xffffffffu);
        expect_model_error([&] { parse_morphable_model(b, "neg.bin"); }, "negative");
    }
    {  // NaN in the mean
        std::vector<std::uint8_t> b = full;
        const float nan = std::numeric_limits<float>::quiet_NaN();
        std::memcpy(b.data() + 12 + 4 * 100, &nan, 4);
        expect_model_error([&] { parse_morphable_model(b, "nan.bin"); }, "NaN");
    }
    {  // a triangle index past the last vertex
        std::vector<std::uint8_t> b = full;
        const std::size_t triangles = 4 + 8 + 41376 + 8 + 2606688 + 8 + 252 + 8;
        put_u32(b, triangles + 4 * 5, 3448);
        expect_model_error([&] { parse_morphable_model(b, "tri.bin"); }, "shape.triangles");
    }
    {  // trailing garbage
        std::vector<std::uint8_t> b = full;
        b.push_back(0);
        expect_model_error([&] { parse_morphable_model(b, "trail.bin"); }, "unexpected bytes");
    }
    expect_model_error([&] { load_morphable_model("/nonexistent/facetween/sfm_shape_1.bin"); },
                       "sfm_shape_1.bin");
}

TEST(BlendshapesFile, LoadsAndRejectsEveryTruncation) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "expression_blendshapes_3448.bin");
    const std::vector<std::uint8_t> full =
        bytes_of(model_dir() / "expression_blendshapes_3448.bin");
    const Blendshapes shapes = parse_blendshapes(full, "b.bin");
    EXPECT_EQ(shapes.deformations.rows(), 10344);
    EXPECT_EQ(shapes.deformations.cols(), 6);
    EXPECT_EQ(shapes.names[3], "happiness");
    for (std::size_t n = 0; n < full.size(); n += (n < 80 ? 1 : 4099))
        expect_model_error([&] { parse_blendshapes(std::span(full.data(), n), "cut.bin"); },
                           "cut.bin");
    std::vector<std::uint8_t> b = full;
    const std::uint64_t huge = std::uint64_t(1) << 60;
    std::memcpy(b.data(), &huge, 8);
    expect_model_error([&] { parse_blendshapes(b, "huge.bin"); }, "blendshapes");
    b = full;
    std::memcpy(b.data() + 8, &huge, 8);  // name length
    expect_model_error([&] { parse_blendshapes(b, "name.bin"); }, "blendshapes[0].name");
}

/// A copy of the model folder in a temporary folder, to corrupt one file at a time.
class ModelFolderCopy : public ::testing::Test {
protected:
    void SetUp() override {
        FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
        for (const char* name :
             {"sfm_shape_3448.bin", "expression_blendshapes_3448.bin", "ibug_to_sfm.txt",
              "sfm_model_contours.json", "sfm_3448_edge_topology.json"})
            fs::copy_file(model_dir() / name, dir / name);
    }
    void replace(const std::string& name, const std::string& text) {
        test::write_bytes(dir / name, text);
    }
    void replace_in(const std::string& name, const std::string& from, const std::string& to) {
        std::string text = test::read_bytes(dir / name);
        const std::size_t at = text.find(from);
        ASSERT_NE(at, std::string::npos);
        text.replace(at, from.size(), to);
        replace(name, text);
    }
    test::TempDir dir;
};

TEST_F(ModelFolderCopy, LoadsTheCopy) {
    const FaceModel face = load_face_model(dir.path());
    EXPECT_EQ(face.model.vertex_count(), 3448);
    EXPECT_EQ(face.dir, dir.path());
}

TEST_F(ModelFolderCopy, MissingFilesAreNamed) {
    for (const char* name : {"expression_blendshapes_3448.bin", "ibug_to_sfm.txt",
                             "sfm_model_contours.json", "sfm_3448_edge_topology.json"}) {
        const std::string saved = test::read_bytes(dir / name);
        fs::remove(dir / name);
        const std::string stem = fs::path(name).stem().string();
        expect_model_error([&] { load_face_model(dir.path()); },
                           stem.substr(0, stem.find("_3448")));
        replace(name, saved);
    }
    fs::remove(dir / "sfm_shape_3448.bin");
    expect_model_error([&] { load_face_model(dir.path()); }, "sfm_shape");
}

TEST_F(ModelFolderCopy, CorruptCompanionFilesAreNamedWithTheirField) {
    replace_in("ibug_to_sfm.txt", "31 =   114", "31 =   99999");
    expect_model_error([&] { load_face_model(dir.path()); }, "landmark_mappings.31");
    replace("ibug_to_sfm.txt", "[landmark_mappings\n9 = = 3\n");
    expect_model_error([&] { load_face_model(dir.path()); }, "ibug_to_sfm.txt");
    // A fuzz finding: toml11 3.7 read past its buffer on this; it is refused before parsing.
    replace("ibug_to_sfm.txt", "'\x8a'");
    expect_model_error([&] { load_face_model(dir.path()); }, "not ASCII");
    fs::copy_file(model_dir() / "ibug_to_sfm.txt", dir / "ibug_to_sfm.txt",
                  fs::copy_options::overwrite_existing);

    replace_in("sfm_model_contours.json", "380", "-3");
    expect_model_error([&] { load_face_model(dir.path()); }, "right_contour[0]");
    replace("sfm_model_contours.json", "{\"model_contour\": {\"right_contour\": [1, 2]");
    expect_model_error([&] { load_face_model(dir.path()); }, "not valid JSON");
    replace("sfm_model_contours.json", "{\"model_contour\": {\"right_contour\": [1, 2]}}");
    expect_model_error([&] { load_face_model(dir.path()); }, "left_contour");
    fs::copy_file(model_dir() / "sfm_model_contours.json", dir / "sfm_model_contours.json",
                  fs::copy_options::overwrite_existing);

    replace_in("sfm_3448_edge_topology.json", "\"value0\": 193", "\"value0\": 6737");
    expect_model_error([&] { load_face_model(dir.path()); }, "adjacent_faces[0].value0");
    fs::copy_file(model_dir() / "sfm_3448_edge_topology.json", dir / "sfm_3448_edge_topology.json",
                  fs::copy_options::overwrite_existing);

    // Blendshapes of another model size.
    std::string blend = test::read_bytes(model_dir() / "expression_blendshapes_3448.bin");
    replace("expression_blendshapes_3448.bin", std::string("\0\0\0\0\0\0\0\0", 8));
    EXPECT_EQ(load_face_model(dir.path()).model.expression_count(), 0);  // no blendshapes is valid
    std::string one(8, '\0');
    one[0] = 1;
    one += std::string("\1\0\0\0\0\0\0\0a", 9);
    const std::int32_t rows = 9, cols = 1;
    one.append(reinterpret_cast<const char*>(&rows), 4)
        .append(reinterpret_cast<const char*>(&cols), 4);
    one += std::string(9 * 4, '\0');
    replace("expression_blendshapes_3448.bin", one);
    expect_model_error([&] { load_face_model(dir.path()); }, "blendshapes have 9 coordinates");
}

TEST(FindModelDir, ExplicitFolderMustHoldTheFiles) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    EXPECT_EQ(find_model_dir(model_dir()), model_dir());
    test::TempDir empty;
    expect_model_error([&] { find_model_dir(empty.path()); }, "scripts/setup.sh");
}

TEST(FindModelDir, UsesTheEnvironmentThenSaysWhatWasTried) {
    FACETWEEN_REQUIRE_DATA(model_dir() / "sfm_shape_3448.bin");
    test::TempDir cache;
    const char* old_data = std::getenv("FACETWEEN_DATA");
    const std::string saved_data = old_data ? old_data : "";
    const char* old_cache = std::getenv("XDG_CACHE_HOME");
    const std::string saved_cache = old_cache ? old_cache : "";
    ::setenv("FACETWEEN_DATA", model_dir().c_str(), 1);
    EXPECT_EQ(find_model_dir(), model_dir());
    ::setenv("FACETWEEN_DATA", (cache.path() / "nothing").c_str(), 1);
    ::setenv("XDG_CACHE_HOME", cache.path().c_str(), 1);
    try {
        const fs::path found = find_model_dir();
        // Only acceptable when the installed share folder holds a model.
        EXPECT_NE(found, cache.path() / "nothing");
    } catch (const Error& e) {
        EXPECT_EQ(e.kind(), ErrorKind::model);
        const std::string what = e.what();
        EXPECT_NE(what.find((cache.path() / "nothing").string()), std::string::npos) << what;
        EXPECT_NE(what.find((cache.path() / "facetween" / "sfm").string()), std::string::npos)
            << what;
        EXPECT_NE(what.find("scripts/setup.sh"), std::string::npos) << what;
    }
    if (old_data)
        ::setenv("FACETWEEN_DATA", saved_data.c_str(), 1);
    else
        ::unsetenv("FACETWEEN_DATA");
    if (old_cache)
        ::setenv("XDG_CACHE_HOME", saved_cache.c_str(), 1);
    else
        ::unsetenv("XDG_CACHE_HOME");
}

}  // namespace
}  // namespace facetween::model
