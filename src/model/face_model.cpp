#include "facetween/model/face_model.hpp"

#include <algorithm>
#include <cstdlib>
#include <sstream>

#include <nlohmann/json.hpp>
#include <toml.hpp>

#include "facetween/core/error.hpp"
#include "facetween/model/checksums.hpp"

#ifndef FACETWEEN_INSTALL_MODEL_DIR
#define FACETWEEN_INSTALL_MODEL_DIR "/usr/local/share/facetween/sfm"
#endif

namespace facetween::model {
namespace fs = std::filesystem;
namespace {

std::string read_text(const fs::path& path) {
    const std::vector<std::uint8_t> bytes = read_model_file(path, std::uintmax_t(1) << 28);
    return {bytes.begin(), bytes.end()};
}

nlohmann::json read_json(const fs::path& path) {
    const std::string text = read_text(path);
    try {
        return nlohmann::json::parse(text);
    } catch (const std::exception& e) {
        fail(ErrorKind::model, "{}: not valid JSON: {}", path.string(), e.what());
    }
}

/// A JSON array of vertex indices in [0, vertex_count).
std::vector<int> index_array(const nlohmann::json& value, Eigen::Index vertex_count,
                             const fs::path& path, const std::string& field) {
    if (!value.is_array())
        fail(ErrorKind::model, "{}: {}: expected an array of vertex indices", path.string(), field);
    std::vector<int> out;
    for (std::size_t i = 0; i < value.size(); ++i) {
        const nlohmann::json& v = value[i];
        if (!v.is_number_integer() || v.get<long long>() < 0 || v.get<long long>() >= vertex_count)
            fail(ErrorKind::model, "{}: {}[{}]: expected a vertex index in [0, {}), found {}",
                 path.string(), field, i, vertex_count, v.dump());
        out.push_back(v.get<int>());
    }
    if (out.empty())
        fail(ErrorKind::model, "{}: {}: is empty", path.string(), field);
    return out;
}

const nlohmann::json& member(const nlohmann::json& object, const char* key, const fs::path& path,
                             const std::string& where) {
    if (!object.is_object() || !object.contains(key))
        fail(ErrorKind::model, "{}: {}: missing field '{}'", path.string(), where, key);
    return object[key];
}

bool holds_model(const fs::path& dir) {
    std::error_code ec;
    if (!fs::is_directory(dir, ec) || !fs::is_regular_file(dir / "ibug_to_sfm.txt", ec))
        return false;
    for (const auto& entry : fs::directory_iterator(dir, ec))
        if (entry.path().extension() == ".bin")
            return true;
    return false;
}

/// Files of `dir` whose names start with `prefix` and end with `suffix`, sorted; the one named
/// prefix + number + suffix first when present.
std::vector<fs::path> candidates(const fs::path& dir, const std::string& prefix,
                                 const std::string& suffix, const std::string& number) {
    std::vector<fs::path> found;
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(dir, ec)) {
        const std::string name = entry.path().filename().string();
        if (name.size() >= prefix.size() + suffix.size() && name.starts_with(prefix) &&
            name.ends_with(suffix))
            found.push_back(entry.path());
    }
    std::sort(found.begin(), found.end());
    const auto preferred = std::find(found.begin(), found.end(), dir / (prefix + number + suffix));
    if (preferred != found.end())
        std::rotate(found.begin(), preferred, preferred + 1);
    return found;
}

}  // namespace

LandmarkMapping load_landmark_mapping(const fs::path& path, Eigen::Index vertex_count) {
    const std::string text = read_text(path);
    // toml11 3.7 reads past its buffer on some malformed non-ASCII input (fuzz_model_text,
    // docs/FUZZING.md); the mapping is ASCII, so anything else is refused before it parses.
    for (std::size_t i = 0; i < text.size(); ++i) {
        const auto c = static_cast<unsigned char>(text[i]);
        if (c >= 0x80 || (c < 0x20 && c != '\t' && c != '\n' && c != '\r') || c == 0x7f)
            fail(ErrorKind::model, "{}: byte {} (0x{:02x}) is not ASCII text", path.string(), i, c);
    }
    LandmarkMapping mapping;
    try {
        std::istringstream stream(text);
        const toml::value data = toml::parse(stream, path.string());
        if (!data.is_table() || !data.contains("landmark_mappings"))
            fail(ErrorKind::model, "{}: missing table [landmark_mappings]", path.string());
        const toml::value& table = data.at("landmark_mappings");
        if (!table.is_table())
            fail(ErrorKind::model, "{}: landmark_mappings: expected a table", path.string());
        std::vector<std::pair<int, int>> pairs;
        for (const auto& [key, value] : table.as_table()) {
            int number = 0;
            try {
                std::size_t used = 0;
                number = std::stoi(key, &used);
                if (used != key.size())
                    number = 0;
            } catch (const std::exception&) {
                number = 0;
            }
            if (number < 1 || number > 68)
                fail(ErrorKind::model,
                     "{}: landmark_mappings: key '{}' is not an ibug point number 1-68",
                     path.string(), key);
            if (!value.is_integer() || value.as_integer() < 0 || value.as_integer() >= vertex_count)
                fail(ErrorKind::model,
                     "{}: landmark_mappings.{}: expected a vertex index in [0, {})", path.string(),
                     key, vertex_count);
            pairs.emplace_back(number - 1, static_cast<int>(value.as_integer()));
        }
        if (pairs.size() < 6)
            fail(ErrorKind::model, "{}: landmark_mappings: {} entries, at least 6 needed",
                 path.string(), pairs.size());
        std::sort(pairs.begin(), pairs.end());
        for (const auto& [landmark, vertex] : pairs) {
            mapping.landmark.push_back(landmark);
            mapping.vertex.push_back(vertex);
        }
        if (data.contains("contour_landmarks")) {
            const toml::value& contour = data.at("contour_landmarks");
            for (const char* side : {"right", "left"}) {
                std::vector<int>& out =
                    side[0] == 'r' ? mapping.contour_right : mapping.contour_left;
                if (!contour.is_table() || !contour.contains(side))
                    continue;
                const toml::value& list = contour.at(side);
                if (!list.is_array())
                    fail(ErrorKind::model, "{}: contour_landmarks.{}: expected an array",
                         path.string(), side);
                for (const toml::value& v : list.as_array()) {
                    if (!v.is_integer() || v.as_integer() < 1 || v.as_integer() > 68)
                        fail(ErrorKind::model,
                             "{}: contour_landmarks.{}: expected ibug numbers 1-68", path.string(),
                             side);
                    out.push_back(static_cast<int>(v.as_integer()) - 1);
                }
            }
        }
    } catch (const Error&) {
        throw;
    } catch (const std::exception& e) {
        fail(ErrorKind::model, "{}: not a valid landmark mapping: {}", path.string(), e.what());
    }
    return mapping;
}

ContourVertices load_contour_vertices(const fs::path& path, Eigen::Index vertex_count) {
    const nlohmann::json doc = read_json(path);
    const nlohmann::json& contour = member(doc, "model_contour", path, "top level");
    ContourVertices out;
    out.right = index_array(member(contour, "right_contour", path, "model_contour"), vertex_count,
                            path, "model_contour.right_contour");
    out.left = index_array(member(contour, "left_contour", path, "model_contour"), vertex_count,
                           path, "model_contour.left_contour");
    return out;
}

EdgeTopology load_edge_topology(const fs::path& path, Eigen::Index vertex_count,
                                Eigen::Index triangle_count) {
    const nlohmann::json doc = read_json(path);
    const nlohmann::json& topology = member(doc, "edge_topology", path, "top level");
    EdgeTopology out;
    const auto read_pairs = [&](const char* key, Eigen::Index bound,
                                std::vector<std::array<int, 2>>& pairs) {
        const nlohmann::json& list = member(topology, key, path, "edge_topology");
        if (!list.is_array())
            fail(ErrorKind::model, "{}: edge_topology.{}: expected an array", path.string(), key);
        pairs.reserve(list.size());
        for (std::size_t i = 0; i < list.size(); ++i) {
            std::array<int, 2> pair{};
            for (int k = 0; k < 2; ++k) {
                const char* name = k == 0 ? "value0" : "value1";
                const std::string where = fmt::format("edge_topology.{}[{}]", key, i);
                const nlohmann::json& v = member(list[i], name, path, where);
                // Stored 1-based, 0 = none.
                if (!v.is_number_integer() || v.get<long long>() < 0 || v.get<long long>() > bound)
                    fail(ErrorKind::model,
                         "{}: {}.{}: expected an index in [0, {}] (1-based, 0 = none), found {}",
                         path.string(), where, name, bound, v.dump());
                pair[k] = v.get<int>() - 1;
            }
            pairs.push_back(pair);
        }
    };
    read_pairs("adjacent_faces", triangle_count, out.adjacent_faces);
    read_pairs("adjacent_vertices", vertex_count, out.adjacent_vertices);
    if (out.adjacent_faces.size() != out.adjacent_vertices.size())
        fail(ErrorKind::model, "{}: edge_topology: {} adjacent_faces but {} adjacent_vertices",
             path.string(), out.adjacent_faces.size(), out.adjacent_vertices.size());
    for (std::size_t i = 0; i < out.adjacent_vertices.size(); ++i)
        if (out.adjacent_vertices[i][0] < 0 || out.adjacent_vertices[i][1] < 0)
            fail(ErrorKind::model,
                 "{}: edge_topology.adjacent_vertices[{}]: an edge needs two vertices",
                 path.string(), i);
    return out;
}

fs::path find_model_dir(const fs::path& explicit_dir) {
    if (!explicit_dir.empty()) {
        if (holds_model(explicit_dir))
            return explicit_dir;
        fail(ErrorKind::model,
             "model folder {} does not hold the model files (ibug_to_sfm.txt and a .bin shape "
             "model); run "
             "scripts/setup.sh or pass the folder of the SFM files",
             explicit_dir.string());
    }
    std::vector<fs::path> tried;
    if (const char* data = std::getenv("FACETWEEN_DATA"); data && *data)
        tried.emplace_back(data);
    if (const char* cache = std::getenv("XDG_CACHE_HOME"); cache && *cache)
        tried.push_back(fs::path(cache) / "facetween" / "sfm");
    else if (const char* home = std::getenv("HOME"); home && *home)
        tried.push_back(fs::path(home) / ".cache" / "facetween" / "sfm");
    tried.emplace_back(FACETWEEN_INSTALL_MODEL_DIR);
    std::string list;
    for (const fs::path& dir : tried) {
        if (holds_model(dir))
            return dir;
        list += (list.empty() ? "" : ", ") + dir.string();
    }
    fail(ErrorKind::model,
         "face model files not found (looked in {}); run scripts/setup.sh, or pass --model DIR or "
         "set "
         "FACETWEEN_DATA to the folder of the SFM files",
         list);
}

FaceModel load_face_model(const fs::path& dir) {
    FaceModel face;
    face.dir = dir;
    std::error_code ec;
    if (!fs::is_directory(dir, ec))
        fail(ErrorKind::model, "model folder {} does not exist; run scripts/setup.sh",
             dir.string());
    // Each reader checks its file against SHA256SUMS itself (read_model_file); this copy only
    // records which files were covered. A malformed SHA256SUMS is reported before anything else.
    const std::optional<Checksums> sums = read_checksums(dir);
    if (sums)
        face.integrity.checksums = sums->file;
    const auto record = [&](const fs::path& path) {
        if (sums && sums->sha256.contains(path.filename().string()))
            face.integrity.verified.push_back(path);
        else
            face.integrity.unchecked.push_back(path);
    };

    std::vector<fs::path> shapes = candidates(dir, "sfm_shape_", ".bin", "");
    bool loaded = false;
    for (const fs::path& path : shapes) {
        face.model = load_morphable_model(path);  // a named shape file must be valid
        record(path);
        loaded = true;
        break;
    }
    if (!loaded) {
        for (const fs::path& path : candidates(dir, "", ".bin", "")) {
            if (path.filename().string().starts_with("expression_blendshapes_"))
                continue;
            try {
                face.model = load_morphable_model(path);
                record(path);
                loaded = true;
                break;
            } catch (const Error&) {
                continue;
            }
        }
    }
    if (!loaded)
        fail(ErrorKind::model, "{}: no shape model (sfm_shape_*.bin) found; run scripts/setup.sh",
             dir.string());
    const Eigen::Index vertices = face.model.vertex_count();
    const std::string number = std::to_string(vertices);

    const std::vector<fs::path> blend = candidates(dir, "expression_blendshapes_", ".bin", number);
    if (blend.empty())
        fail(ErrorKind::model,
             "{}: no expression blendshapes (expression_blendshapes_{}.bin); run scripts/setup.sh",
             dir.string(), number);
    Blendshapes shapes_found = load_blendshapes(blend.front());
    record(blend.front());
    if (shapes_found.deformations.cols() > 0 &&
        shapes_found.deformations.rows() != face.model.mean.size())
        fail(ErrorKind::model,
             "{}: blendshapes have {} coordinates but the shape model has {} ({} vertices)",
             blend.front().string(), shapes_found.deformations.rows(), face.model.mean.size(),
             vertices);
    face.model.blendshapes = std::move(shapes_found.deformations);
    if (face.model.blendshapes.cols() == 0)
        face.model.blendshapes.resize(face.model.mean.size(), 0);
    face.model.blendshape_names = std::move(shapes_found.names);

    face.landmarks = load_landmark_mapping(dir / "ibug_to_sfm.txt", vertices);
    record(dir / "ibug_to_sfm.txt");
    face.contour = load_contour_vertices(dir / "sfm_model_contours.json", vertices);
    record(dir / "sfm_model_contours.json");
    const std::vector<fs::path> topology = candidates(dir, "sfm_", "_edge_topology.json", number);
    if (topology.empty())
        fail(ErrorKind::model,
             "{}: no edge topology (sfm_{}_edge_topology.json); run scripts/setup.sh", dir.string(),
             number);
    face.edges = load_edge_topology(topology.front(), vertices, face.model.triangles.rows());
    record(topology.front());
    return face;
}

}  // namespace facetween::model
