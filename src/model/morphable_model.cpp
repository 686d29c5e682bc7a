#include "facetween/model/morphable_model.hpp"

#include <cmath>
#include <cstring>
#include <limits>

#include "facetween/core/error.hpp"
#include "facetween/core/normals.hpp"
#include "facetween/model/checksums.hpp"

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
        error_at(field, what, pos_);
    }

    /// The same for a value that starts at `byte` (a plausibility check after parsing).
    [[noreturn]] void error_at(const std::string& field, const std::string& what,
                               std::size_t byte) const {
        fail(ErrorKind::model, "{}: {}: {} (at byte {} of {})", name_, field, what, byte,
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
    /// Byte offsets of the first value of mean, basis and eigenvalues (for messages).
    std::size_t mean_at = 0, basis_at = 0, eigenvalues_at = 0;
};

/// Size of a cereal matrix's header (int32 rows, int32 cols) before its values.
constexpr std::size_t matrix_header_bytes = 2 * sizeof(std::int32_t);

PcaFields read_pca(ArchiveReader& in, const std::string& what) {
    PcaFields pca;
    pca.mean_at = in.position() + matrix_header_bytes;
    pca.mean = in.vector(what + ".mean");
    pca.basis_at = in.position() + matrix_header_bytes;
    pca.basis = in.matrix(what + ".basis");
    pca.eigenvalues_at = in.position() + matrix_header_bytes;
    pca.eigenvalues = in.vector(what + ".eigenvalues");
    const std::uint64_t n = in.count(3 * sizeof(std::int32_t), what + ".triangles");
    pca.triangles.resize(static_cast<Eigen::Index>(n), 3);
    const std::uint8_t* triangle_bytes = in.take(n * 3 * sizeof(std::int32_t));
    if (n > 0)
        std::memcpy(pca.triangles.data(), triangle_bytes, n * 3 * sizeof(std::int32_t));
    return pca;
}

// Plausibility bounds, checked on every load (with or without SHA256SUMS), so that a corrupt
// file cannot become a face metres wide. The Surrey model is in millimetres (a head is about
// 200 mm). Measured on sfm_shape_3448.bin and expression_blendshapes_3448.bin: mean coordinates
// within +-105.3 mm; basis entries in [-0.101, 0.129], column lengths 1 +- 2e-9 (orthonormal);
// eigenvalues 45.6 to 56502 mm^2 (standard deviations 6.8 to 238 mm); blendshape offsets within
// +-29.1 mm; texture coordinates exactly in [0, 1]. The bounds in mm leave a wide margin for
// other resolutions and models of the same kind (4x the largest standard deviation, 9x the mean's
// extent, 34x the largest offset); the unit basis columns and the UV square are exact by
// definition, so those get only a rounding tolerance (basis) or none (UVs).
constexpr float plausible_mm = 1000.0f;  ///< |mean coordinate|, |blendshape offset|, sqrt(variance)
constexpr float basis_length_tolerance = 0.01f;  ///< basis column length within 1 +- this

const char* axis_name(Eigen::Index coordinate) {
    return coordinate % 3 == 0 ? "x" : coordinate % 3 == 1 ? "y" : "z";
}

/// Throws unless every entry of the 3V-long `coordinates` (mm) is within +-plausible_mm.
void check_millimetres(const ArchiveReader& in, const Eigen::VectorXf& coordinates,
                       const std::string& field, const char* what, std::size_t first_byte) {
    for (Eigen::Index i = 0; i < coordinates.size(); ++i)
        if (std::abs(coordinates(i)) > plausible_mm)
            in.error_at(field,
                        fmt::format("vertex {} has {} {} = {:g} mm, beyond the plausible +-{:g} mm",
                                    i / 3, what, axis_name(i), coordinates(i), plausible_mm),
                        first_byte + static_cast<std::size_t>(i) * sizeof(float));
}

/// The shape model's values: mean and variances in plausible millimetres, the basis orthonormal
/// enough that no entry exceeds 1 (+ tolerance) and every column has unit length.
void check_plausible_shape(const ArchiveReader& in, const PcaFields& shape) {
    check_millimetres(in, shape.mean, "shape.mean", "coordinate", shape.mean_at);
    const Eigen::MatrixXf& basis = shape.basis;
    for (Eigen::Index k = 0; k < basis.cols(); ++k) {
        for (Eigen::Index i = 0; i < basis.rows(); ++i)
            if (std::abs(basis(i, k)) > 1 + basis_length_tolerance)
                in.error_at("shape.basis",
                            fmt::format("component {} has {:g} at vertex {} {}, beyond the "
                                        "+-1 of an orthonormal basis",
                                        k, basis(i, k), i / 3, axis_name(i)),
                            shape.basis_at +
                                static_cast<std::size_t>(k * basis.rows() + i) * sizeof(float));
        const float length = basis.col(k).norm();
        if (std::abs(length - 1) > basis_length_tolerance)
            in.error_at(
                "shape.basis",
                fmt::format("component {} has length {:g}, not 1 (the basis is orthonormal)", k,
                            length),
                shape.basis_at + static_cast<std::size_t>(k * basis.rows()) * sizeof(float));
    }
    for (Eigen::Index k = 0; k < shape.eigenvalues.size(); ++k) {
        const float variance = shape.eigenvalues(k);
        if (!(variance > 0) || variance > plausible_mm * plausible_mm)
            in.error_at("shape.eigenvalues",
                        fmt::format("component {} has variance {:g} mm^2; expected > 0 and at "
                                    "most {:g} mm^2 (a standard deviation of {:g} mm)",
                                    k, variance, plausible_mm * plausible_mm, plausible_mm),
                        shape.eigenvalues_at + static_cast<std::size_t>(k) * sizeof(float));
    }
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
    const std::size_t uvs_at = in.position();
    const std::uint8_t* p = in.take(uv_count * 2 * sizeof(double));
    for (Eigen::Index i = 0; i < vertices * 2; ++i) {
        double value;
        std::memcpy(&value, p + i * sizeof(double), sizeof(double));
        // Also refuses NaN and infinity. Texture coordinates are in the unit square by definition.
        if (!(value >= 0 && value <= 1))
            in.error_at("texture_coordinates",
                        fmt::format("vertex {} has {} = {:g}, outside [0, 1]", i / 2,
                                    i % 2 == 0 ? "u" : "v", value),
                        uvs_at + static_cast<std::size_t>(i) * sizeof(double));
        uvs.data()[i] = static_cast<float>(value);
    }
    if (in.left() != 0)
        in.error("end",
                 fmt::format("{} unexpected bytes after the texture coordinates", in.left()));
    // After the whole file parsed: a truncated or misaligned file is reported as such first.
    check_plausible_shape(in, shape);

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
    std::vector<std::size_t> columns_at;  // byte offset of each deformation's first value
    for (std::uint64_t j = 0; j < n; ++j) {
        const std::string field = fmt::format("blendshapes[{}]", j);
        result.names.push_back(in.string(field + ".name"));
        columns_at.push_back(in.position() + matrix_header_bytes);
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
    for (std::size_t j = 0; j < columns.size(); ++j)
        check_millimetres(in, columns[j], fmt::format("blendshapes[{}].deformation", j), "offset",
                          columns_at[j]);
    const Eigen::Index rows = columns.empty() ? 0 : columns.front().size();
    result.deformations.resize(rows, static_cast<Eigen::Index>(columns.size()));
    for (std::size_t j = 0; j < columns.size(); ++j)
        result.deformations.col(static_cast<Eigen::Index>(j)) = columns[j];
    return result;
}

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

}  // namespace facetween::model
