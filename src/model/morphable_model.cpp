#include "facetween/model/morphable_model.hpp"

#include <cmath>
#include <cstring>
#include <limits>

#include <Eigen/Geometry>

#include "facetween/core/error.hpp"
#include "facetween/io/files.hpp"

namespace facetween::model {
namespace {

/// Bounds-checked little-endian reader over an untrusted cereal binary archive: every count is
/// checked against the bytes left before anything is allocated.
class ArchiveReader {
public:
    ArchiveReader(std::span<const std::uint8_t> bytes, const std::string& name)
        : bytes_(bytes), name_(name) {}

    std::size_t left() const noexcept { return bytes_.size() - pos_; }
    std::size_t position() const noexcept { return pos_; }

    [[noreturn]] void error(const std::string& field, const std::string& what) const {
        fail(ErrorKind::model, "{}: {}: {} (at byte {} of {})", name_, field, what, pos_,
             bytes_.size());
    }

    void need(std::uint64_t count, std::uint64_t size, const std::string& field) const {
        if (size != 0 && count > left() / size)
            error(field,
                  fmt::format(
                      "declares {} x {} bytes but only {} are left (file truncated or corrupt)",
                      count, size, left()));
    }

    template <typename T>
    T scalar(const std::string& field) {
        need(1, sizeof(T), field);
        T value;
        std::memcpy(&value, bytes_.data() + pos_, sizeof(T));
        pos_ += sizeof(T);
        return value;
    }

    /// cereal Eigen matrix: int32 rows, int32 cols, column-major float32.
    Eigen::MatrixXf matrix(const std::string& field) {
        const std::int32_t rows = scalar<std::int32_t>(field + ".rows");
        const std::int32_t cols = scalar<std::int32_t>(field + ".cols");
        if (rows < 0 || cols < 0)
            error(field, fmt::format("negative size {} x {}", rows, cols));
        const std::uint64_t count =
            static_cast<std::uint64_t>(rows) * static_cast<std::uint64_t>(cols);
        need(count, sizeof(float), fmt::format("{} ({} x {} floats)", field, rows, cols));
        Eigen::MatrixXf m(rows, cols);
        if (count > 0)
            std::memcpy(m.data(), bytes_.data() + pos_, count * sizeof(float));
        pos_ += count * sizeof(float);
        // Not for an empty matrix: Eigen would still walk its (up to 2^31) empty columns.
        if (count > 0 && !m.allFinite())
            error(field, "holds NaN or infinite values");
        return m;
    }

    Eigen::VectorXf vector(const std::string& field) {
        const std::size_t start = pos_;
        Eigen::MatrixXf m = matrix(field);
        if (m.cols() != 1 && !(m.rows() == 0 && m.cols() == 0)) {
            pos_ = start;
            error(field,
                  fmt::format("expected a column vector, found {} x {}", m.rows(), m.cols()));
        }
        return m.size() == 0 ? Eigen::VectorXf() : Eigen::VectorXf(m.col(0));
    }

    std::uint64_t count(std::uint64_t element_size, const std::string& field) {
        const std::uint64_t n = scalar<std::uint64_t>(field + ".count");
        need(n, element_size, field);
        return n;
    }

    std::string string(const std::string& field) {
        const std::uint64_t n = count(1, field);
        std::string s(reinterpret_cast<const char*>(bytes_.data() + pos_), n);
        pos_ += n;
        return s;
    }

    const std::uint8_t* take(std::size_t n) {
        const std::uint8_t* p = bytes_.data() + pos_;
        pos_ += n;
        return p;
    }

private:
    std::span<const std::uint8_t> bytes_;
    const std::string& name_;
    std::size_t pos_ = 0;
};

struct PcaFields {
    Eigen::VectorXf mean;
    Eigen::MatrixXf basis;
    Eigen::VectorXf eigenvalues;
    MatrixX3i triangles;
};

PcaFields read_pca(ArchiveReader& in, const std::string& what) {
    PcaFields pca;
    pca.mean = in.vector(what + ".mean");
    pca.basis = in.matrix(what + ".basis");
    pca.eigenvalues = in.vector(what + ".eigenvalues");
    const std::uint64_t n = in.count(3 * sizeof(std::int32_t), what + ".triangles");
    pca.triangles.resize(static_cast<Eigen::Index>(n), 3);
    const std::uint8_t* triangle_bytes = in.take(n * 3 * sizeof(std::int32_t));
    if (n > 0)
        std::memcpy(pca.triangles.data(), triangle_bytes, n * 3 * sizeof(std::int32_t));
    return pca;
}

}  // namespace

MorphableModel parse_morphable_model(std::span<const std::uint8_t> bytes, const std::string& name) {
    ArchiveReader in(bytes, name);
    const std::uint32_t version = in.scalar<std::uint32_t>("version");
    if (version != 1)
        in.error("version",
                 fmt::format("unsupported MorphableModel version {} (only version 1, the "
                             "shape-only SFM files, is supported)",
                             version));
    PcaFields shape = read_pca(in, "shape");
    const Eigen::Index coords = shape.mean.size();
    if (coords == 0 || coords % 3 != 0)
        in.error("shape.mean", fmt::format("length {} is not a positive multiple of 3", coords));
    const Eigen::Index vertices = coords / 3;
    if (shape.basis.rows() != coords)
        in.error("shape.basis",
                 fmt::format("has {} rows but the mean has {}", shape.basis.rows(), coords));
    if (shape.eigenvalues.size() != shape.basis.cols())
        in.error("shape.eigenvalues", fmt::format("has {} entries but the basis has {} columns",
                                                  shape.eigenvalues.size(), shape.basis.cols()));
    if ((shape.eigenvalues.array() < 0).any())
        in.error("shape.eigenvalues", "holds a negative variance");
    if (shape.triangles.rows() == 0)
        in.error("shape.triangles", "is empty");
    if (shape.triangles.minCoeff() < 0 || shape.triangles.maxCoeff() >= vertices)
        in.error("shape.triangles",
                 fmt::format("holds vertex index {} outside [0, {})",
                             shape.triangles.minCoeff() < 0 ? shape.triangles.minCoeff()
                                                            : shape.triangles.maxCoeff(),
                             vertices));
    read_pca(in, "colour");  // the SFM's colour model is empty; its content is not used

    const std::uint64_t uv_count = in.count(2 * sizeof(double), "texture_coordinates");
    if (uv_count != static_cast<std::uint64_t>(vertices))
        in.error("texture_coordinates",
                 fmt::format("has {} entries but the model has {} vertices", uv_count, vertices));
    MatrixX2f uvs(vertices, 2);
    const std::uint8_t* p = in.take(uv_count * 2 * sizeof(double));
    for (Eigen::Index i = 0; i < vertices * 2; ++i) {
        double value;
        std::memcpy(&value, p + i * sizeof(double), sizeof(double));
        if (!std::isfinite(value))
            in.error("texture_coordinates", "holds NaN or infinite values");
        uvs.data()[i] = static_cast<float>(value);
    }
    if (in.left() != 0)
        in.error("end",
                 fmt::format("{} unexpected bytes after the texture coordinates", in.left()));

    MorphableModel model;
    model.mean = std::move(shape.mean);
    model.basis = std::move(shape.basis);
    model.eigenvalues = std::move(shape.eigenvalues);
    model.triangles = std::move(shape.triangles);
    model.uvs = std::move(uvs);
    model.blendshapes.resize(coords, 0);
    return model;
}

Blendshapes parse_blendshapes(std::span<const std::uint8_t> bytes, const std::string& name) {
    ArchiveReader in(bytes, name);
    // Each blendshape takes at least 16 bytes (name length + matrix size).
    const std::uint64_t n = in.count(16, "blendshapes");
    Blendshapes result;
    std::vector<Eigen::VectorXf> columns;
    for (std::uint64_t j = 0; j < n; ++j) {
        const std::string field = fmt::format("blendshapes[{}]", j);
        result.names.push_back(in.string(field + ".name"));
        columns.push_back(in.vector(field + ".deformation"));
        if (columns.back().size() == 0 || columns.back().size() % 3 != 0)
            in.error(
                field + ".deformation",
                fmt::format("length {} is not a positive multiple of 3", columns.back().size()));
        if (columns.back().size() != columns.front().size())
            in.error(field + ".deformation",
                     fmt::format("has {} entries but blendshapes[0] has {}", columns.back().size(),
                                 columns.front().size()));
    }
    if (in.left() != 0)
        in.error("end", fmt::format("{} unexpected bytes after the last blendshape", in.left()));
    const Eigen::Index rows = columns.empty() ? 0 : columns.front().size();
    result.deformations.resize(rows, static_cast<Eigen::Index>(columns.size()));
    for (std::size_t j = 0; j < columns.size(); ++j)
        result.deformations.col(static_cast<Eigen::Index>(j)) = columns[j];
    return result;
}

namespace {
std::vector<std::uint8_t> read_model_file(const std::filesystem::path& path) {
    try {
        return io::read_file(path);
    } catch (const Error& e) {
        throw Error(ErrorKind::model,
                    fmt::format("{} (model file; run scripts/setup.sh to install it)", e.what()));
    }
}
}  // namespace

MorphableModel load_morphable_model(const std::filesystem::path& path) {
    return parse_morphable_model(read_model_file(path), path.string());
}

Blendshapes load_blendshapes(const std::filesystem::path& path) {
    return parse_blendshapes(read_model_file(path), path.string());
}

Mesh MorphableModel::instance(const Eigen::VectorXf& alpha, const Eigen::VectorXf& psi) const {
    if (alpha.size() > identity_count())
        fail(ErrorKind::usage, "identity has {} coefficients but the model has {}", alpha.size(),
             identity_count());
    if (psi.size() > expression_count())
        fail(ErrorKind::usage, "expression has {} weights but the model has {}", psi.size(),
             expression_count());
    if (!alpha.allFinite() || !psi.allFinite())
        fail(ErrorKind::usage, "model coefficients hold NaN or infinity");
    Eigen::VectorXf shape = mean;
    if (alpha.size() > 0) {
        const Eigen::Index k = alpha.size();
        const Eigen::VectorXf scaled = eigenvalues.head(k).array().sqrt() * alpha.array();
        shape.noalias() += basis.leftCols(k) * scaled;
    }
    if (psi.size() > 0)
        shape.noalias() += blendshapes.leftCols(psi.size()) * psi;
    Mesh mesh;
    mesh.vertices = Eigen::Map<const MatrixX3f>(shape.data(), vertex_count(), 3);
    mesh.triangles = triangles;
    mesh.uvs = uvs;
    compute_vertex_normals(mesh.vertices, mesh.triangles, mesh.normals);
    return mesh;
}

void compute_vertex_normals(const MatrixX3f& vertices, const MatrixX3i& triangles,
                            MatrixX3f& normals) {
    normals.setZero(vertices.rows(), 3);
    for (Eigen::Index f = 0; f < triangles.rows(); ++f) {
        const int a = triangles(f, 0), b = triangles(f, 1), c = triangles(f, 2);
        const Eigen::Vector3f pa = vertices.row(a), pb = vertices.row(b), pc = vertices.row(c);
        const Eigen::Vector3f n = (pb - pa).cross(pc - pa);  // length = 2 x area: area weighting
        normals.row(a) += n;
        normals.row(b) += n;
        normals.row(c) += n;
    }
    for (Eigen::Index v = 0; v < normals.rows(); ++v) {
        const float length = normals.row(v).norm();
        if (length > 0 && std::isfinite(length))
            normals.row(v) /= length;
        else
            normals.row(v) = Eigen::RowVector3f(0, 0, 1);
    }
}

}  // namespace facetween::model
