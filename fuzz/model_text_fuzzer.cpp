// libFuzzer target: the model's text companions (ibug_to_sfm.txt TOML landmark mapping,
// sfm_model_contours.json, sfm_*_edge_topology.json) on arbitrary text. The first byte picks
// the reader; the rest is written to a file in a private temporary folder, since the readers
// take paths. Every input must load or throw Error(model).

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "facetween/core/error.hpp"
#include "facetween/model/face_model.hpp"

namespace {

const std::filesystem::path& scratch_dir() {
    static const std::filesystem::path dir = [] {
        auto d = std::filesystem::temp_directory_path() /
                 ("facetween-fuzz-model-text-" + std::to_string(::getpid()));
        std::filesystem::create_directories(d);
        return d;
    }();
    return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace facetween;
    if (size == 0)
        return 0;
    constexpr Eigen::Index vertex_count = 1000, triangle_count = 2000;
    const int which = data[0] % 3;
    const std::filesystem::path path = scratch_dir() / (which == 0   ? "ibug_to_sfm.txt"
                                                        : which == 1 ? "contours.json"
                                                                     : "topology.json");
    std::ofstream(path, std::ios::binary | std::ios::trunc)
        .write(reinterpret_cast<const char*>(data + 1), static_cast<std::streamsize>(size - 1));
    try {
        if (which == 0) {
            const model::LandmarkMapping m = model::load_landmark_mapping(path, vertex_count);
            if (m.landmark.size() != m.vertex.size())
                std::abort();
            for (const int v : m.vertex)
                if (v < 0 || v >= vertex_count)
                    std::abort();
        } else if (which == 1) {
            const model::ContourVertices c = model::load_contour_vertices(path, vertex_count);
            for (const auto* side : {&c.right, &c.left})
                for (const int v : *side)
                    if (v < 0 || v >= vertex_count)
                        std::abort();
        } else {
            const model::EdgeTopology t =
                model::load_edge_topology(path, vertex_count, triangle_count);
            if (t.adjacent_faces.size() != t.adjacent_vertices.size())
                std::abort();
        }
    } catch (const Error& e) {
        if (e.kind() != ErrorKind::model)
            std::abort();
    }
    return 0;
}
