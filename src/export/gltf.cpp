#include "facetween/export/gltf.hpp"

#include <tiny_gltf.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "facetween/core/error.hpp"
#include "facetween/core/normals.hpp"
#include "facetween/core/version.hpp"
#include "facetween/export/png.hpp"
#include "facetween/io/files.hpp"
#include "mesh_checks.hpp"

namespace facetween::exporter {
namespace fs = std::filesystem;

namespace {

constexpr int array_buffer = 34962;          // GL_ARRAY_BUFFER
constexpr int element_array_buffer = 34963;  // GL_ELEMENT_ARRAY_BUFFER

/// Builds the single binary buffer and its views / accessors.
class GlbBuilder {
public:
    explicit GlbBuilder(tinygltf::Model& model) : model_(model) { model_.buffers.emplace_back(); }

    /// A buffer view over `bytes` (4-byte aligned); returns its index.
    int view(const void* bytes, std::size_t size, int target) {
        std::vector<unsigned char>& data = model_.buffers[0].data;
        while (data.size() % 4 != 0)
            data.push_back(0);
        tinygltf::BufferView view;
        view.buffer = 0;
        view.byteOffset = data.size();
        view.byteLength = size;
        view.target = target;
        const auto* begin = static_cast<const unsigned char*>(bytes);
        data.insert(data.end(), begin, begin + size);
        model_.bufferViews.push_back(view);
        return static_cast<int>(model_.bufferViews.size()) - 1;
    }

    /// A float accessor of `columns` components (VEC2 / VEC3 / SCALAR) over `rows` rows of
    /// contiguous row-major data; min / max written when asked (POSITION and animation input).
    int floats(const float* data, Eigen::Index rows, int columns, int target, bool bounds) {
        tinygltf::Accessor accessor;
        accessor.bufferView = view(data, sizeof(float) * rows * columns, target);
        accessor.componentType = TINYGLTF_COMPONENT_TYPE_FLOAT;
        accessor.count = static_cast<std::size_t>(rows);
        accessor.type = columns == 1   ? TINYGLTF_TYPE_SCALAR
                        : columns == 2 ? TINYGLTF_TYPE_VEC2
                                       : TINYGLTF_TYPE_VEC3;
        if (bounds) {
            accessor.minValues.assign(columns, std::numeric_limits<double>::infinity());
            accessor.maxValues.assign(columns, -std::numeric_limits<double>::infinity());
            for (Eigen::Index r = 0; r < rows; ++r) {
                for (int c = 0; c < columns; ++c) {
                    const double v = data[r * columns + c];
                    accessor.minValues[c] = std::min(accessor.minValues[c], v);
                    accessor.maxValues[c] = std::max(accessor.maxValues[c], v);
                }
            }
        }
        model_.accessors.push_back(accessor);
        return static_cast<int>(model_.accessors.size()) - 1;
    }

    /// The triangle index accessor: unsigned short when every index fits, else unsigned int.
    int indices(const MatrixX3i& triangles, Eigen::Index vertex_count) {
        tinygltf::Accessor accessor;
        const std::size_t n = static_cast<std::size_t>(triangles.size());
        if (vertex_count <= 65535) {
            std::vector<std::uint16_t> small(n);
            for (std::size_t i = 0; i < n; ++i)
                small[i] = static_cast<std::uint16_t>(triangles.data()[i]);
            accessor.bufferView = view(small.data(), small.size() * 2, element_array_buffer);
            accessor.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT;
        } else {
            accessor.bufferView = view(triangles.data(), n * 4, element_array_buffer);
            accessor.componentType = TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT;
        }
        accessor.count = n;
        accessor.type = TINYGLTF_TYPE_SCALAR;
        model_.accessors.push_back(accessor);
        return static_cast<int>(model_.accessors.size()) - 1;
    }

private:
    tinygltf::Model& model_;
};

/// The one material, "face": matte (metallic 0, roughness 0.8), its base colour `texture`
/// embedded as PNG with a mipmapped, clamped sampler, or a skin tone when there is none.
void add_material(tinygltf::Model& model, GlbBuilder& builder, const Image* texture) {
    tinygltf::Material material;
    material.name = "face";
    material.pbrMetallicRoughness.metallicFactor = 0.0;
    material.pbrMetallicRoughness.roughnessFactor = 0.8;
    if (texture) {
        const std::vector<std::uint8_t> png = encode_png(*texture);
        tinygltf::Image image;
        image.name = "face_texture";
        image.mimeType = "image/png";
        image.bufferView = builder.view(png.data(), png.size(), 0);
        model.bufferViews.back().target = 0;  // image data: no GPU buffer target
        model.images.push_back(image);
        tinygltf::Sampler sampler;
        sampler.magFilter = TINYGLTF_TEXTURE_FILTER_LINEAR;
        sampler.minFilter = TINYGLTF_TEXTURE_FILTER_LINEAR_MIPMAP_LINEAR;
        sampler.wrapS = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
        sampler.wrapT = TINYGLTF_TEXTURE_WRAP_CLAMP_TO_EDGE;
        model.samplers.push_back(sampler);
        tinygltf::Texture base_colour;
        base_colour.source = 0;
        base_colour.sampler = 0;
        model.textures.push_back(base_colour);
        material.pbrMetallicRoughness.baseColorTexture.index = 0;
    } else {
        material.pbrMetallicRoughness.baseColorFactor = {0.85, 0.7, 0.62, 1.0};
    }
    model.materials.push_back(material);
}

}  // namespace

void write_glb(const fs::path& path, const GlbInput& input) {
    const std::string name = path.string();
    const Mesh& a = input.a;
    detail::check_mesh(a, name + ": mesh A");
    const Eigen::Index n = a.vertex_count();
    if (a.triangle_count() == 0)
        fail(ErrorKind::internal, "{}: mesh A has no triangles", name);
    if (input.b_vertices.rows() != n)
        fail(ErrorKind::internal, "{}: mesh A has {} vertices but B has {}", name, n,
             input.b_vertices.rows());
    if (input.b_normals.rows() != 0 && input.b_normals.rows() != n)
        fail(ErrorKind::internal, "{}: mesh A has {} vertices but B has {} normals", name, n,
             input.b_normals.rows());
    detail::check_finite(input.b_vertices, name + ": mesh B vertices");
    detail::check_finite(input.b_normals, name + ": mesh B normals");
    if (!(input.duration_s > 0) || !std::isfinite(input.duration_s))
        fail(ErrorKind::internal, "{}: animation duration {} s is not positive", name,
             input.duration_s);
    if (!(input.metres_per_unit > 0) || !std::isfinite(input.metres_per_unit))
        fail(ErrorKind::internal, "{}: metres_per_unit {} is not positive", name,
             input.metres_per_unit);

    // Unit normals (the validator refuses others): given ones are renormalised, missing ones
    // computed from the surface.
    MatrixX3f normals_a, normals_b;
    const auto unit = [](const MatrixX3f& given, const MatrixX3f& vertices,
                         const MatrixX3i& triangles, MatrixX3f& out) {
        if (given.rows() == 0) {
            compute_vertex_normals(vertices, triangles, out);
            return;
        }
        out = given;
        for (Eigen::Index v = 0; v < out.rows(); ++v) {
            const float length = out.row(v).norm();
            if (length > 1e-12f)
                out.row(v) /= length;
            else
                out.row(v) << 0.0f, 0.0f, 1.0f;
        }
    };
    unit(a.normals, a.vertices, a.triangles, normals_a);
    unit(input.b_normals, input.b_vertices, a.triangles, normals_b);
    const MatrixX3f position_delta = input.b_vertices - a.vertices;
    const MatrixX3f normal_delta = normals_b - normals_a;

    tinygltf::Model model;
    model.asset.version = "2.0";
    model.asset.generator = std::string("facetween ") + version_string;
    GlbBuilder builder(model);

    const bool textured = a.uvs.rows() == n && !input.texture.empty();
    add_material(model, builder, textured ? &input.texture : nullptr);

    // One glTF mesh and node per part (the face: the rows before every part's), each with its
    // morph target "B" and the same material (the parts' texels are in the face's texture).
    std::vector<MeshPart> groups;
    const Eigen::Index face_vertices = a.parts.empty() ? n : a.parts.front().first_vertex;
    const Eigen::Index face_triangles =
        a.parts.empty() ? a.triangle_count() : a.parts.front().first_triangle;
    groups.push_back({"face", 0, face_vertices, 0, face_triangles});
    groups.insert(groups.end(), a.parts.begin(), a.parts.end());
    tinygltf::Scene scene;
    scene.name = "facetween";
    for (const MeshPart& group : groups) {
        const Eigen::Index v0 = group.first_vertex, count = group.vertex_count;
        const MatrixX3f positions = a.vertices.middleRows(v0, count);
        const MatrixX3f normals = normals_a.middleRows(v0, count);
        const MatrixX3f dp = position_delta.middleRows(v0, count);
        const MatrixX3f dn = normal_delta.middleRows(v0, count);
        const MatrixX3i triangles =
            (a.triangles.middleRows(group.first_triangle, group.triangle_count).array() - int(v0))
                .matrix();
        tinygltf::Primitive primitive;
        primitive.mode = TINYGLTF_MODE_TRIANGLES;
        primitive.attributes["POSITION"] =
            builder.floats(positions.data(), count, 3, array_buffer, true);
        primitive.attributes["NORMAL"] =
            builder.floats(normals.data(), count, 3, array_buffer, false);
        if (a.uvs.rows() == n) {
            const MatrixX2f uvs = a.uvs.middleRows(v0, count);
            primitive.attributes["TEXCOORD_0"] =
                builder.floats(uvs.data(), count, 2, array_buffer, false);
        }
        primitive.indices = builder.indices(triangles, count);
        primitive.targets.push_back({
            {"POSITION", builder.floats(dp.data(), count, 3, array_buffer, true)},
            {"NORMAL", builder.floats(dn.data(), count, 3, array_buffer, false)},
        });
        primitive.material = 0;

        tinygltf::Mesh mesh;
        mesh.name = group.name;
        mesh.primitives.push_back(primitive);
        mesh.weights = {0.0};
        tinygltf::Value::Array target_names{tinygltf::Value(std::string("B"))};
        tinygltf::Value::Object extras;
        extras["targetNames"] = tinygltf::Value(target_names);
        mesh.extras = tinygltf::Value(extras);
        model.meshes.push_back(mesh);

        tinygltf::Node node;
        node.name = group.name;
        node.mesh = int(model.meshes.size()) - 1;
        node.scale = {input.metres_per_unit, input.metres_per_unit, input.metres_per_unit};
        model.nodes.push_back(node);
        scene.nodes.push_back(int(model.nodes.size()) - 1);
    }
    model.scenes.push_back(scene);
    model.defaultScene = 0;

    const float times[3] = {0.0f, static_cast<float>(input.duration_s / 2),
                            static_cast<float>(input.duration_s)};
    const float weights[3] = {0.0f, 1.0f, 0.0f};
    tinygltf::AnimationSampler sampler;
    sampler.input = builder.floats(times, 3, 1, 0, true);
    sampler.output = builder.floats(weights, 3, 1, 0, false);
    model.bufferViews[model.accessors[sampler.input].bufferView].target = 0;
    model.bufferViews[model.accessors[sampler.output].bufferView].target = 0;
    sampler.interpolation = "LINEAR";
    tinygltf::Animation animation;
    animation.name = "morph";
    animation.samplers.push_back(sampler);
    for (std::size_t node = 0; node < model.nodes.size(); ++node) {
        tinygltf::AnimationChannel channel;
        channel.sampler = 0;
        channel.target_node = int(node);
        channel.target_path = "weights";
        animation.channels.push_back(channel);
    }
    model.animations.push_back(animation);

    std::ostringstream stream;
    tinygltf::TinyGLTF writer;
    if (!writer.WriteGltfSceneToStream(&model, stream, false, true))
        fail(ErrorKind::output, "cannot write {}: the glTF serialiser failed", name);
    const std::string bytes = stream.str();
    io::write_file_atomic(
        path, std::span(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()));
}

}  // namespace facetween::exporter
