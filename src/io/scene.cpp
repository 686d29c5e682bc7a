#include "facetween/io/scene.hpp"

#include <algorithm>

#include <cmath>
#include <cstring>

#include <nlohmann/json.hpp>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"

namespace facetween::io {
namespace fs = std::filesystem;
namespace {

constexpr int scene_version = 1;
/// Far more than any face model; bounds what an untrusted scene.json can make us allocate.
constexpr long max_count = 10'000'000;

template <typename Matrix>
void write_matrix(const fs::path& path, const Matrix& m) {
    const auto* bytes = reinterpret_cast<const std::uint8_t*>(m.data());
    io::write_file_atomic(path, {bytes, std::size_t(m.size()) * sizeof(typename Matrix::Scalar)});
}

/// Reads `rows` x Matrix::ColsAtCompileTime values of a row-major matrix; the file must hold
/// exactly that many bytes.
template <typename Matrix>
Matrix read_matrix(const fs::path& path, long rows) {
    Matrix m(rows, Matrix::ColsAtCompileTime);
    const std::size_t expected = std::size_t(m.size()) * sizeof(typename Matrix::Scalar);
    const std::vector<std::uint8_t> bytes = io::read_file(path, expected + 1);
    if (bytes.size() != expected)
        fail(ErrorKind::input, "{}: {} bytes, expected {} ({} rows)", path.string(), bytes.size(),
             expected, rows);
    std::memcpy(m.data(), bytes.data(), expected);
    return m;
}

void check_finite(const fs::path& path, const float* values, std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) {
        if (!std::isfinite(values[i]))
            fail(ErrorKind::input, "{}: value {} is not finite", path.string(), i);
    }
}

nlohmann::json points_json(const std::vector<Eigen::Vector2f>& points) {
    nlohmann::json list = nlohmann::json::array();
    for (const Eigen::Vector2f& p : points)
        list.push_back({p.x(), p.y()});
    return list;
}

std::vector<Eigen::Vector2f> points_from_json(const nlohmann::json& list, const fs::path& file) {
    std::vector<Eigen::Vector2f> points;
    for (const nlohmann::json& p : list) {
        const Eigen::Vector2f uv(p.at(0).get<float>(), p.at(1).get<float>());
        if (!std::isfinite(uv.x()) || !std::isfinite(uv.y()) || uv.minCoeff() < 0 ||
            uv.maxCoeff() > 1)
            fail(ErrorKind::input, "{}: a uv landmark is outside [0, 1]", file.string());
        points.push_back(uv);
    }
    return points;
}

nlohmann::json light_json(const ShLight& light, const Eigen::Matrix3f& frame) {
    nlohmann::json sh = nlohmann::json::array(), rows = nlohmann::json::array();
    for (int k = 0; k < ShLight::count; ++k)
        sh.push_back(
            {light.coefficients(k, 0), light.coefficients(k, 1), light.coefficients(k, 2)});
    for (int r = 0; r < 3; ++r)
        rows.push_back({frame(r, 0), frame(r, 1), frame(r, 2)});
    return {{"sh", sh}, {"frame", rows}};
}

/// One light of scene.json: Error(input) naming the file unless it is 9 x 3 finite coefficients
/// and a rotation.
void light_from_json(const nlohmann::json& j, const fs::path& file, ShLight& light,
                     Eigen::Matrix3f& frame) {
    for (int k = 0; k < ShLight::count; ++k)
        for (int c = 0; c < 3; ++c)
            light.coefficients(k, c) = j.at("sh").at(k).at(c).get<float>();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            frame(r, c) = j.at("frame").at(r).at(c).get<float>();
    if (!light.is_finite() || !frame.allFinite() || !(frame.transpose() * frame).isIdentity(1e-3f))
        fail(ErrorKind::input, "{}: a light is not finite or its frame is not a rotation",
             file.string());
}

nlohmann::json parts_json(const std::vector<ScenePart>& parts) {
    nlohmann::json list = nlohmann::json::array();
    for (const ScenePart& p : parts)
        list.push_back({{"name", p.name},
                        {"vertices", {p.first_vertex, p.vertex_count}},
                        {"triangles", {p.first_triangle, p.triangle_count}},
                        {"patch", {p.patch.left, p.patch.top, p.patch.width, p.patch.height}}});
    return list;
}

/// The parts of scene.json: Error(input) naming the file unless every range lies within the
/// scene's `vertices` and `triangles` rows and every patch within [0, 1]^2.
std::vector<ScenePart> parts_from_json(const nlohmann::json& list, const fs::path& file,
                                       long vertices, long triangles) {
    std::vector<ScenePart> parts;
    for (const nlohmann::json& j : list) {
        ScenePart p;
        p.name = j.at("name").get<std::string>();
        p.first_vertex = j.at("vertices").at(0).get<long>();
        p.vertex_count = j.at("vertices").at(1).get<long>();
        p.first_triangle = j.at("triangles").at(0).get<long>();
        p.triangle_count = j.at("triangles").at(1).get<long>();
        const nlohmann::json& r = j.at("patch");
        p.patch = {r.at(0).get<float>(), r.at(1).get<float>(), r.at(2).get<float>(),
                   r.at(3).get<float>()};
        const bool ranges = p.first_vertex >= 0 && p.vertex_count >= 0 &&
                            p.first_vertex + p.vertex_count <= vertices && p.first_triangle >= 0 &&
                            p.triangle_count >= 0 &&
                            p.first_triangle + p.triangle_count <= triangles;
        const bool patch = std::isfinite(p.patch.left) && std::isfinite(p.patch.top) &&
                           std::isfinite(p.patch.width) && std::isfinite(p.patch.height) &&
                           p.patch.left >= 0 && p.patch.top >= 0 && p.patch.width > 0 &&
                           p.patch.height > 0 && p.patch.right() <= 1 && p.patch.bottom() <= 1;
        if (!ranges || !patch)
            fail(ErrorKind::input, "{}: part '{}' has rows or a patch out of range", file.string(),
                 p.name);
        parts.push_back(std::move(p));
    }
    return parts;
}

}  // namespace

std::vector<Eigen::Vector2f> part_patch_corners(const std::vector<ScenePart>& parts) {
    std::vector<Eigen::Vector2f> corners;
    for (const ScenePart& p : parts) {
        for (const Eigen::Vector2f& c : {Eigen::Vector2f(p.patch.left, p.patch.top),
                                         Eigen::Vector2f(p.patch.right(), p.patch.top),
                                         Eigen::Vector2f(p.patch.left, p.patch.bottom()),
                                         Eigen::Vector2f(p.patch.right(), p.patch.bottom())}) {
            const bool known = std::any_of(corners.begin(), corners.end(), [&](const auto& q) {
                return (q - c).squaredNorm() < 1e-10f;
            });
            if (!known)
                corners.push_back(c);
        }
    }
    return corners;
}

namespace {

/// The rows of the skin's triangles (those before every part's) and whether the cap is drawn.
Eigen::Index skin_triangles(const Scene& scene) {
    Eigen::Index rows = scene.triangles.rows();
    for (const ScenePart& p : scene.parts)
        rows = std::min(rows, p.first_triangle);
    return rows;
}

bool cap_drawn(const Scene& scene, bool parts) {
    return !(parts && std::any_of(scene.parts.begin(), scene.parts.end(),
                                  [](const ScenePart& p) { return p.name == "mouth"; }));
}

}  // namespace

MatrixX3i drawn_triangles(const Scene& scene, bool parts) {
    const Eigen::Index skin = skin_triangles(scene);
    const Eigen::Index cap = cap_drawn(scene, parts) ? scene.mouth_cap.rows() : 0;
    const Eigen::Index rest = parts ? scene.triangles.rows() - skin : 0;
    MatrixX3i out(skin + cap + rest, 3);
    out.topRows(skin) = scene.triangles.topRows(skin);
    out.middleRows(skin, cap) = scene.mouth_cap.topRows(cap);
    out.bottomRows(rest) = scene.triangles.bottomRows(rest);
    return out;
}

std::vector<MeshPart> drawn_parts(const Scene& scene, bool parts) {
    std::vector<MeshPart> out;
    if (!parts)
        return out;
    const Eigen::Index cap = cap_drawn(scene, parts) ? scene.mouth_cap.rows() : 0;
    for (const ScenePart& p : scene.parts) {
        MeshPart part = p;
        part.first_triangle += cap;
        out.push_back(std::move(part));
    }
    return out;
}

void write_scene(const fs::path& dir, const Scene& scene) {
    const Eigen::Index n = scene.a.rows();
    if (n == 0 || scene.b.rows() != n || scene.uvs.rows() != n || scene.triangles.rows() == 0 ||
        scene.texture_a.empty() || scene.texture_a.width != scene.texture_b.width ||
        scene.texture_a.height != scene.texture_b.height ||
        scene.uv_landmarks_a.size() != scene.uv_landmarks_b.size() ||
        (scene.has_albedo() && (scene.albedo_a.width != scene.texture_a.width ||
                                scene.albedo_b.width != scene.texture_a.width))) {
        fail(ErrorKind::internal, "write_scene: inconsistent scene ({} / {} vertices, {} uvs)", n,
             scene.b.rows(), scene.uvs.rows());
    }
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec)
        fail(ErrorKind::output, "cannot create {}: {}", dir.string(), ec.message());
    write_matrix(dir / "a.bin", scene.a);
    write_matrix(dir / "b.bin", scene.b);
    write_matrix(dir / "triangles.bin", scene.triangles);
    if (scene.mouth_cap.rows() > 0)
        write_matrix(dir / "mouth_cap.bin", scene.mouth_cap);
    write_matrix(dir / "uvs.bin", scene.uvs);
    io::save_image(dir / "texture_a.png", scene.texture_a);
    io::save_image(dir / "texture_b.png", scene.texture_b);
    const Eigen::Vector3f& c = scene.framing.center;
    nlohmann::json json = {
        {"version", scene_version},
        {"vertices", n},
        {"triangles", scene.triangles.rows()},
        {"files",
         {{"a", "a.bin"},
          {"b", "b.bin"},
          {"triangles", "triangles.bin"},
          {"uvs", "uvs.bin"},
          {"texture_a", "texture_a.png"},
          {"texture_b", "texture_b.png"}}},
        {"uv_landmarks_a", points_json(scene.uv_landmarks_a)},
        {"uv_landmarks_b", points_json(scene.uv_landmarks_b)},
        {"framing", {{"center", {c.x(), c.y(), c.z()}}, {"radius", scene.framing.radius}}}};
    if (scene.mouth_cap.rows() > 0) {
        json["mouth_cap_triangles"] = scene.mouth_cap.rows();
        json["files"]["mouth_cap"] = "mouth_cap.bin";
    }
    if (!scene.parts.empty())
        json["parts"] = parts_json(scene.parts);
    if (scene.has_albedo()) {
        io::save_image(dir / "albedo_a.png", scene.albedo_a);
        io::save_image(dir / "albedo_b.png", scene.albedo_b);
        json["files"]["albedo_a"] = "albedo_a.png";
        json["files"]["albedo_b"] = "albedo_b.png";
        json["lights"] = nlohmann::json::array();
        for (int i = 0; i < 2; ++i)
            json["lights"].push_back(light_json(scene.lights[i], scene.light_frames[i]));
    }
    io::write_text_atomic(dir / "scene.json", json.dump(1) + "\n");
}

Scene read_scene(const fs::path& dir) {
    const fs::path json_path = dir / "scene.json";
    const std::vector<std::uint8_t> text = io::read_file(json_path, 16 << 20);
    Scene scene;
    long n = 0, f = 0, caps = 0;
    bool lights = false;
    try {
        const nlohmann::json json = nlohmann::json::parse(text.begin(), text.end());
        if (json.at("version").get<int>() != scene_version)
            fail(ErrorKind::input, "{}: version {} (this build reads {})", json_path.string(),
                 json.at("version").dump(), scene_version);
        n = json.at("vertices").get<long>();
        f = json.at("triangles").get<long>();
        // Scenes without a mouth cap (older ones, models without a slit) have no count.
        caps = json.value("mouth_cap_triangles", 0L);
        if (n < 3 || n > max_count || f < 1 || f > max_count || caps < 0 || caps > max_count)
            fail(ErrorKind::input, "{}: {} vertices, {} triangles out of range", json_path.string(),
                 n, f);
        scene.uv_landmarks_a = points_from_json(json.at("uv_landmarks_a"), json_path);
        scene.uv_landmarks_b = points_from_json(json.at("uv_landmarks_b"), json_path);
        const nlohmann::json& framing = json.at("framing");
        for (int k = 0; k < 3; ++k)
            scene.framing.center[k] = framing.at("center").at(k).get<float>();
        scene.framing.radius = framing.at("radius").get<float>();
        // Scenes of jobs without the light stage (and older ones) have no lights or albedos.
        if (json.contains("lights")) {
            lights = true;
            if (json.at("lights").size() != 2)
                fail(ErrorKind::input, "{}: expected two lights", json_path.string());
            for (int i = 0; i < 2; ++i)
                light_from_json(json.at("lights").at(i), json_path, scene.lights[i],
                                scene.light_frames[i]);
        }
        if (json.contains("parts"))
            scene.parts = parts_from_json(json.at("parts"), json_path, n, f);
    } catch (const nlohmann::json::exception& e) {
        fail(ErrorKind::input, "{}: {}", json_path.string(), e.what());
    }
    if (!scene.framing.center.allFinite() || !std::isfinite(scene.framing.radius) ||
        scene.framing.radius <= 0)
        fail(ErrorKind::input, "{}: the framing is not finite and positive", json_path.string());
    if (scene.uv_landmarks_a.size() != scene.uv_landmarks_b.size() ||
        scene.uv_landmarks_a.size() < 3)
        fail(ErrorKind::input, "{}: {} and {} uv landmarks (expected the same count, >= 3)",
             json_path.string(), scene.uv_landmarks_a.size(), scene.uv_landmarks_b.size());

    scene.a = read_matrix<MatrixX3f>(dir / "a.bin", n);
    scene.b = read_matrix<MatrixX3f>(dir / "b.bin", n);
    scene.uvs = read_matrix<MatrixX2f>(dir / "uvs.bin", n);
    scene.triangles = read_matrix<MatrixX3i>(dir / "triangles.bin", f);
    check_finite(dir / "a.bin", scene.a.data(), std::size_t(scene.a.size()));
    check_finite(dir / "b.bin", scene.b.data(), std::size_t(scene.b.size()));
    check_finite(dir / "uvs.bin", scene.uvs.data(), std::size_t(scene.uvs.size()));
    if (scene.triangles.minCoeff() < 0 || scene.triangles.maxCoeff() >= n)
        fail(ErrorKind::input, "{}: a vertex index is outside [0, {})",
             (dir / "triangles.bin").string(), n);
    if (caps > 0) {
        scene.mouth_cap = read_matrix<MatrixX3i>(dir / "mouth_cap.bin", caps);
        if (scene.mouth_cap.minCoeff() < 0 || scene.mouth_cap.maxCoeff() >= n)
            fail(ErrorKind::input, "{}: a vertex index is outside [0, {})",
                 (dir / "mouth_cap.bin").string(), n);
    } else {
        scene.mouth_cap.resize(0, 3);
    }

    scene.texture_a = io::load_image(dir / "texture_a.png");
    scene.texture_b = io::load_image(dir / "texture_b.png");
    if (scene.texture_a.channels != 3 || scene.texture_b.channels != 3 ||
        scene.texture_a.width != scene.texture_b.width ||
        scene.texture_a.height != scene.texture_b.height)
        fail(ErrorKind::input, "{}: texture_a.png and texture_b.png must be RGB of one size",
             dir.string());
    if (lights) {
        scene.albedo_a = io::load_image(dir / "albedo_a.png");
        scene.albedo_b = io::load_image(dir / "albedo_b.png");
        for (const Image* albedo : {&scene.albedo_a, &scene.albedo_b})
            if (albedo->channels != 3 || albedo->width != scene.texture_a.width ||
                albedo->height != scene.texture_a.height)
                fail(ErrorKind::input,
                     "{}: albedo_a.png and albedo_b.png must be RGB of the "
                     "textures' size",
                     dir.string());
    }
    return scene;
}

}  // namespace facetween::io
