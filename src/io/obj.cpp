#include "facetween/io/obj.hpp"

#include <charconv>
#include <cmath>
#include <limits>
#include <vector>

#include <fmt/format.h>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"

namespace facetween::io {
namespace fs = std::filesystem;

namespace {

void check_mesh(const Mesh& mesh, const std::string& name) {
    const Eigen::Index n = mesh.vertex_count();
    if (mesh.uvs.rows() != 0 && mesh.uvs.rows() != n)
        fail(ErrorKind::internal, "{}: the mesh has {} vertices but {} uvs", name, n,
             mesh.uvs.rows());
    if (mesh.normals.rows() != 0 && mesh.normals.rows() != n)
        fail(ErrorKind::internal, "{}: the mesh has {} vertices but {} normals", name, n,
             mesh.normals.rows());
    for (Eigen::Index f = 0; f < mesh.triangle_count(); ++f) {
        for (int k = 0; k < 3; ++k) {
            const int index = mesh.triangles(f, k);
            if (index < 0 || index >= n)
                fail(ErrorKind::internal, "{}: triangle {} uses vertex {} of {}", name, f, index,
                     n);
        }
    }
    if (const std::string problem = mesh_parts_problem(mesh); !problem.empty())
        fail(ErrorKind::internal, "{}: {}", name, problem);
}

// ---- parsing ------------------------------------------------------------------------------

bool is_space(char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f';
}

/// Splits a line into whitespace-separated tokens (into a reused buffer).
void tokenize(std::string_view line, std::vector<std::string_view>& tokens) {
    tokens.clear();
    std::size_t i = 0;
    while (i < line.size()) {
        while (i < line.size() && is_space(line[i]))
            ++i;
        const std::size_t start = i;
        while (i < line.size() && !is_space(line[i]))
            ++i;
        if (i > start)
            tokens.push_back(line.substr(start, i - start));
    }
}

bool parse_float(std::string_view token, float& value) {
    if (!token.empty() && token.front() == '+')
        token.remove_prefix(1);
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    return ec == std::errc() && end == token.data() + token.size() && std::isfinite(value);
}

bool parse_int(std::string_view token, long long& value) {
    if (!token.empty() && token.front() == '+')
        token.remove_prefix(1);
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    return ec == std::errc() && end == token.data() + token.size();
}

struct Corner {
    int v = -1;
    int vt = -1;  // -1: absent
    int vn = -1;
};

class ObjParser {
public:
    ObjParser(std::string_view text, const std::string& name) : text_(text), name_(name) {}

    Mesh parse() {
        std::vector<std::string_view> tokens;
        std::vector<Corner> polygon;
        std::string_view rest = text_;
        while (!rest.empty()) {
            const std::size_t end = rest.find('\n');
            std::string_view line = rest.substr(0, end);
            ++line_;
            rest.remove_prefix(end == std::string_view::npos ? rest.size() : end + 1);
            if (const std::size_t hash = line.find('#'); hash != std::string_view::npos)
                line = line.substr(0, hash);
            tokenize(line, tokens);
            if (tokens.empty())
                continue;
            const std::string_view keyword = tokens.front();
            if (keyword == "v") {
                vertex(tokens);
            } else if (keyword == "vt") {
                texcoord(tokens);
            } else if (keyword == "vn") {
                normal(tokens);
            } else if (keyword == "f") {
                face(tokens, polygon);
            } else if (keyword == "mtllib" || keyword == "usemtl" || keyword == "o" ||
                       keyword == "g" || keyword == "s" || keyword == "l" || keyword == "p" ||
                       keyword == "vp") {
                continue;
            } else {
                error("unsupported statement '{}'", keyword);
            }
        }
        return finish();
    }

private:
    template <typename... Args>
    [[noreturn]] void error(fmt::format_string<Args...> format, Args&&... args) const {
        fail(ErrorKind::input, "{}:{}: {}", name_, line_,
             fmt::format(format, std::forward<Args>(args)...));
    }

    void numbers(const std::vector<std::string_view>& tokens, float* out, std::size_t count) {
        for (std::size_t k = 0; k < count; ++k) {
            if (!parse_float(tokens[k + 1], out[k]))
                error("'{}' is not a finite number", tokens[k + 1]);
        }
    }

    void vertex(const std::vector<std::string_view>& tokens) {
        const std::size_t n = tokens.size() - 1;
        if (n != 3 && n != 4 && n != 6)
            error("'v' needs x y z (optionally w, or r g b), found {} numbers", n);
        float values[6];
        numbers(tokens, values, n);
        positions_.insert(positions_.end(), values, values + 3);
    }

    void texcoord(const std::vector<std::string_view>& tokens) {
        const std::size_t n = tokens.size() - 1;
        if (n < 1 || n > 3)
            error("'vt' needs u [v [w]], found {} numbers", n);
        float values[3] = {0, 0, 0};
        numbers(tokens, values, n);
        texcoords_.push_back(values[0]);
        texcoords_.push_back(values[1]);
    }

    void normal(const std::vector<std::string_view>& tokens) {
        if (tokens.size() != 4)
            error("'vn' needs x y z, found {} numbers", tokens.size() - 1);
        float values[3];
        numbers(tokens, values, 3);
        normals_.insert(normals_.end(), values, values + 3);
    }

    /// A 1-based or negative (relative) OBJ index into `count` elements, as a 0-based index.
    int index(std::string_view token, std::size_t count, const char* what) const {
        long long value = 0;
        if (!parse_int(token, value))
            error("'{}' is not a {} index", token, what);
        if (value < 0)
            value += static_cast<long long>(count) + 1;
        if (value < 1 || value > static_cast<long long>(count))
            error("{} index {} is outside the {} defined so far", what, token, count);
        return static_cast<int>(value - 1);
    }

    void face(const std::vector<std::string_view>& tokens, std::vector<Corner>& polygon) {
        if (tokens.size() < 4)
            error("a face needs at least 3 corners, found {}", tokens.size() - 1);
        polygon.clear();
        for (std::size_t k = 1; k < tokens.size(); ++k) {
            const std::string_view token = tokens[k];
            const std::size_t slash1 = token.find('/');
            Corner corner;
            corner.v = index(token.substr(0, slash1), positions_.size() / 3, "vertex");
            if (slash1 != std::string_view::npos) {
                const std::string_view tail = token.substr(slash1 + 1);
                const std::size_t slash2 = tail.find('/');
                const std::string_view vt = tail.substr(0, slash2);
                if (!vt.empty())
                    corner.vt = index(vt, texcoords_.size() / 2, "texture coordinate");
                if (slash2 != std::string_view::npos) {
                    corner.vn = index(tail.substr(slash2 + 1), normals_.size() / 3, "normal");
                } else if (vt.empty()) {
                    error("corner '{}' is malformed (expected v, v/vt, v//vn or v/vt/vn)", token);
                }
            }
            const int has = (corner.vt >= 0 ? 1 : 0) | (corner.vn >= 0 ? 2 : 0);
            if (corner_kind_ < 0)
                corner_kind_ = has;
            if (has != corner_kind_)
                error(
                    "corner '{}' differs from the others in having a texture coordinate or normal",
                    token);
            polygon.push_back(corner);
        }
        for (std::size_t k = 1; k + 1 < polygon.size(); ++k) {
            corners_.push_back(polygon[0]);
            corners_.push_back(polygon[k]);
            corners_.push_back(polygon[k + 1]);
            corner_lines_.push_back(line_);
        }
    }

    /// Assigns element `element` of `source` (width `width`) to vertex `v` of `target`; refuses a
    /// vertex that gets two different values (a seam).
    void assign(std::vector<int>& assigned, const std::vector<float>& source, int width, int v,
                int element, float* target, int line, const char* what) const {
        if (assigned[v] == element)
            return;
        const float* value = source.data() + static_cast<std::size_t>(element) * width;
        if (assigned[v] >= 0) {
            const float* old = source.data() + static_cast<std::size_t>(assigned[v]) * width;
            for (int c = 0; c < width; ++c) {
                if (old[c] != value[c]) {
                    fail(ErrorKind::input,
                         "{}:{}: vertex {} has two different {}s (seams are not supported: one {} "
                         "per vertex)",
                         name_, line, v + 1, what, what);
                }
            }
            return;
        }
        assigned[v] = element;
        for (int c = 0; c < width; ++c)
            target[c] = value[c];
    }

    Mesh finish() {
        const std::size_t vertex_count = positions_.size() / 3;
        if (vertex_count == 0)
            fail(ErrorKind::input, "{}: no vertices ('v' lines) in the file", name_);
        if (vertex_count > static_cast<std::size_t>(std::numeric_limits<int>::max()))
            fail(ErrorKind::input, "{}: too many vertices", name_);
        Mesh mesh;
        const auto v_count = static_cast<Eigen::Index>(vertex_count);
        mesh.vertices = Eigen::Map<const MatrixX3f>(positions_.data(), v_count, 3);
        const Eigen::Index f_count = static_cast<Eigen::Index>(corners_.size() / 3);
        mesh.triangles.resize(f_count, 3);
        for (Eigen::Index f = 0; f < f_count; ++f)
            for (int k = 0; k < 3; ++k)
                mesh.triangles(f, k) = corners_[f * 3 + k].v;

        const bool has_vt = f_count > 0 && (corner_kind_ & 1);
        const bool has_vn = f_count > 0 && (corner_kind_ & 2);
        std::vector<int> uv_of(has_vt ? vertex_count : 0, -1),
            normal_of(has_vn ? vertex_count : 0, -1);
        if (has_vt)
            mesh.uvs.setZero(v_count, 2);
        if (has_vn)
            mesh.normals.setZero(v_count, 3);
        for (std::size_t c = 0; c < corners_.size(); ++c) {
            const Corner& corner = corners_[c];
            const int line = corner_lines_[c / 3];
            if (has_vt)
                assign(uv_of, texcoords_, 2, corner.v, corner.vt, mesh.uvs.row(corner.v).data(),
                       line, "texture coordinate");
            if (has_vn)
                assign(normal_of, normals_, 3, corner.v, corner.vn,
                       mesh.normals.row(corner.v).data(), line, "normal");
        }
        if (has_vt)
            mesh.uvs.col(1) = (1.0f - mesh.uvs.col(1).array()).matrix();
        return mesh;
    }

    std::string_view text_;
    const std::string& name_;
    int line_ = 0;
    std::vector<float> positions_, texcoords_, normals_;
    std::vector<Corner> corners_;    // 3 per triangle
    std::vector<int> corner_lines_;  // line of each triangle, for messages
    int corner_kind_ = -1;           // bit 0: corners have vt, bit 1: corners have vn
};

}  // namespace

std::string format_obj(const Mesh& mesh, const std::string& mtl_name) {
    check_mesh(mesh, "OBJ");
    fmt::memory_buffer out;
    const auto n = mesh.vertex_count();
    const bool has_uv = mesh.uvs.rows() == n && n > 0;
    const bool has_normal = mesh.normals.rows() == n && n > 0;
    out.reserve(static_cast<std::size_t>(n) * 100 +
                static_cast<std::size_t>(mesh.triangle_count()) * 40);
    fmt::format_to(std::back_inserter(out), "# facetween mesh: {} vertices, {} triangles\n", n,
                   mesh.triangle_count());
    if (!mtl_name.empty())
        fmt::format_to(std::back_inserter(out), "mtllib {}\n", mtl_name);
    for (Eigen::Index i = 0; i < n; ++i)
        fmt::format_to(std::back_inserter(out), "v {} {} {}\n", mesh.vertices(i, 0),
                       mesh.vertices(i, 1), mesh.vertices(i, 2));
    if (has_uv) {
        for (Eigen::Index i = 0; i < n; ++i)
            fmt::format_to(std::back_inserter(out), "vt {} {}\n", mesh.uvs(i, 0),
                           1.0f - mesh.uvs(i, 1));
    }
    if (has_normal) {
        for (Eigen::Index i = 0; i < n; ++i)
            fmt::format_to(std::back_inserter(out), "vn {} {} {}\n", mesh.normals(i, 0),
                           mesh.normals(i, 1), mesh.normals(i, 2));
    }
    if (!mtl_name.empty())
        fmt::format_to(std::back_inserter(out), "usemtl face\n");
    // With parts, each is an object of its own (Blender's importer makes each a mesh), the
    // triangles before them the face's.
    std::size_t next_part = 0;
    if (!mesh.parts.empty())
        fmt::format_to(std::back_inserter(out), "o face\n");
    for (Eigen::Index f = 0; f < mesh.triangle_count(); ++f) {
        while (next_part < mesh.parts.size() && mesh.parts[next_part].first_triangle == f)
            fmt::format_to(std::back_inserter(out), "o {}\n", mesh.parts[next_part++].name);
        out.push_back('f');
        for (int k = 0; k < 3; ++k) {
            const int i = mesh.triangles(f, k) + 1;
            if (has_uv && has_normal)
                fmt::format_to(std::back_inserter(out), " {0}/{0}/{0}", i);
            else if (has_uv)
                fmt::format_to(std::back_inserter(out), " {0}/{0}", i);
            else if (has_normal)
                fmt::format_to(std::back_inserter(out), " {0}//{0}", i);
            else
                fmt::format_to(std::back_inserter(out), " {}", i);
        }
        out.push_back('\n');
    }
    return fmt::to_string(out);
}

void write_obj(const fs::path& obj, const Mesh& mesh, const std::string& texture_png) {
    check_mesh(mesh, obj.string());
    fs::path mtl = obj;
    mtl.replace_extension(".mtl");
    std::string material =
        "# facetween material\n"
        "newmtl face\n"
        "Ka 1 1 1\n"
        "Kd 1 1 1\n"
        "Ks 0 0 0\n"
        "Ns 1\n"
        "d 1\n"
        "illum 1\n";
    if (!texture_png.empty())
        material += fmt::format("map_Kd {}\n", texture_png);
    write_text_atomic(mtl, material);
    write_text_atomic(obj, format_obj(mesh, mtl.filename().string()));
}

Mesh parse_obj(std::string_view text, const std::string& name) {
    return ObjParser(text, name).parse();
}

Mesh read_obj(const fs::path& obj) {
    const std::vector<std::uint8_t> bytes = read_file(obj, std::uintmax_t(1) << 30);
    const std::string name = obj.string();
    return parse_obj(std::string_view(reinterpret_cast<const char*>(bytes.data()), bytes.size()),
                     name);
}

}  // namespace facetween::io
