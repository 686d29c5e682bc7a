#include "facetween/export/mesh_sequence.hpp"

#include <cmath>
#include <exception>
#include <functional>
#include <set>
#include <system_error>
#include <thread>

#include <fmt/format.h>

#include "facetween/core/error.hpp"
#include "facetween/core/normals.hpp"
#include "facetween/export/png.hpp"
#include "facetween/io/obj.hpp"
#include "mesh_checks.hpp"

namespace facetween::exporter {
namespace fs = std::filesystem;

std::string key_frame_stem(float t, const std::vector<float>& all) {
    for (int decimals = 1; decimals < 4; ++decimals) {
        std::set<std::string> names;
        for (float u : all)
            names.insert(fmt::format("t{:.{}f}", u, decimals));
        if (names.size() == all.size())
            return fmt::format("t{:.{}f}", t, decimals);
    }
    return fmt::format("t{:.4f}", t);
}

namespace {

/// The sequence with `count` textures (0, 1 or t.size()): `texture(i, scratch)` gives the i-th,
/// made in `scratch` or held elsewhere.
using TextureAt = std::function<const Image&(std::size_t i, Image& scratch)>;

void write_sequence(const fs::path& folder, const Mesh& a, const MatrixX3f& b_vertices,
                    const std::vector<float>& t, std::size_t count, const TextureAt& texture) {
    const std::string name = (folder / "meshes").string();
    detail::check_mesh(a, name + ": mesh A");
    if (b_vertices.rows() != a.vertex_count())
        fail(ErrorKind::internal, "{}: mesh A has {} vertices but B has {}", name, a.vertex_count(),
             b_vertices.rows());
    detail::check_finite(b_vertices, name + ": mesh B vertices");
    for (float u : t)
        if (!(u >= 0.0f && u <= 1.0f))
            fail(ErrorKind::internal, "{}: t = {} is outside [0, 1]", name, u);
    if (count > 1 && count != t.size())
        fail(ErrorKind::internal, "{}: {} textures for {} key frames", name, count, t.size());

    const fs::path meshes = folder / "meshes", texture_folder = meshes / "textures";
    std::error_code ec;
    fs::create_directories(count == 0 ? meshes : texture_folder, ec);
    if (ec)
        fail(ErrorKind::output, "cannot create {}: {}",
             (count == 0 ? meshes : texture_folder).string(), ec.message());

    std::vector<std::string> stems;
    for (float u : t)
        stems.push_back(key_frame_stem(u, t));
    const auto texture_name = [&](std::size_t i) {
        return count == 1 ? std::string("texture") : stems[i];
    };

    // The PNGs (the slow part) on a second thread, every other one; the OBJs here.
    std::exception_ptr worker_error;
    const auto write_textures = [&](std::size_t first, std::size_t step) {
        Image scratch;
        for (std::size_t i = first; i < count; i += step)
            write_png(texture_folder / (texture_name(i) + ".png"), texture(i, scratch));
    };
    std::thread worker;
    if (count > 1) {
        worker = std::thread([&] {
            try {
                write_textures(1, 2);
            } catch (...) {
                worker_error = std::current_exception();
            }
        });
    }
    try {
        write_textures(0, count > 1 ? 2 : 1);
        Mesh frame;
        frame.triangles = a.triangles;
        frame.uvs = a.uvs;
        frame.parts = a.parts;
        for (std::size_t i = 0; i < t.size(); ++i) {
            frame.vertices = (1.0f - t[i]) * a.vertices + t[i] * b_vertices;
            compute_vertex_normals(frame.vertices, frame.triangles, frame.normals);
            io::write_obj(meshes / (stems[i] + ".obj"), frame,
                          count == 0 ? std::string() : "textures/" + texture_name(i) + ".png");
        }
    } catch (...) {
        if (worker.joinable())
            worker.join();
        throw;
    }
    if (worker.joinable())
        worker.join();
    if (worker_error)
        std::rethrow_exception(worker_error);
}

}  // namespace

void write_mesh_sequence(const fs::path& folder, const Mesh& a, const MatrixX3f& b_vertices,
                         const std::vector<float>& t, const std::vector<Image>& textures) {
    write_sequence(folder, a, b_vertices, t, textures.size(),
                   [&](std::size_t i, Image&) -> const Image& { return textures[i]; });
}

void write_mesh_sequence_from(const fs::path& folder, const Mesh& a, const MatrixX3f& b_vertices,
                              const std::vector<float>& t, const KeyFrameTexture& texture) {
    write_sequence(folder, a, b_vertices, t, t.size(),
                   [&](std::size_t i, Image& scratch) -> const Image& {
                       texture(i, scratch);
                       return scratch;
                   });
}

}  // namespace facetween::exporter
