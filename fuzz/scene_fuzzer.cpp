// libFuzzer target: the viewer's scene folder (OUT/viewer/, untrusted input of `facetween view
// OUT`) with one of its files replaced by arbitrary bytes. The first byte picks the file
// (scene.json, a.bin, b.bin, triangles.bin, uvs.bin, mouth_cap.bin), the rest is its content.
// Every input must read or throw Error(input); what reads must make the mesh and texture morphs
// of the frame engine, or be refused by them with Error(usage), and give a frame.

#include <unistd.h>

#include <array>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "facetween/animate/mesh_morph.hpp"
#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"
#include "facetween/io/scene.hpp"
#include "facetween/morph/texture_morph.hpp"
#include "tiny_scene.hpp"

namespace {
namespace fs = std::filesystem;
using namespace facetween;
using fuzz::scene_files;
using fuzz::tiny_scene;

struct Folder {
    fs::path dir;
    std::vector<std::string> original;  ///< each file's bytes, by index in scene_files
    ~Folder() {
        std::error_code ec;
        fs::remove_all(dir, ec);
    }
};

Folder& folder() {
    static Folder f = [] {
        Folder made;
        made.dir = fs::temp_directory_path() / ("facetween-scene-fuzz-" + std::to_string(getpid()));
        io::write_scene(made.dir, tiny_scene());
        for (const char* name : scene_files) {
            const std::vector<std::uint8_t> bytes = io::read_file(made.dir / name);
            made.original.emplace_back(bytes.begin(), bytes.end());
        }
        return made;
    }();
    return f;
}

void put(const fs::path& path, const char* data, std::size_t size) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(data, std::streamsize(size));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    if (size == 0)
        return 0;
    Folder& f = folder();
    const std::size_t which = data[0] % scene_files.size();
    const fs::path path = f.dir / scene_files[which];
    put(path, reinterpret_cast<const char*>(data + 1), size - 1);
    try {
        const io::Scene scene = io::read_scene(f.dir);
        try {
            const animate::MeshMorph mesh(scene.a, scene.b, scene.triangles);
            const morph::TextureMorph texture(scene.texture_a, scene.texture_b,
                                              scene.uv_landmarks_a, scene.uv_landmarks_b);
            MatrixX3f vertices(scene.a.rows(), 3), normals(scene.a.rows(), 3);
            mesh.evaluate(0.37f, vertices, normals);
            Image frame(scene.texture_a.width, scene.texture_a.height, 3);
            texture.frame(0.37f, frame);
            if (!vertices.allFinite() || !normals.allFinite())
                std::abort();
        } catch (const Error& e) {
            if (e.kind() != ErrorKind::usage)
                std::abort();
        }
    } catch (const Error& e) {
        if (e.kind() != ErrorKind::input)
            std::abort();
    }
    const std::string& original = f.original[which];
    put(path, original.data(), original.size());
    return 0;
}
