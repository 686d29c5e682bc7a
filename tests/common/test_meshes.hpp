#pragma once
// Synthetic meshes for geometry and rendering tests: shapes whose normals and pictures are known.

#include <cmath>
#include <numbers>
#include <random>

#include "facetween/core/mesh.hpp"

namespace facetween::test {

/// A UV sphere of `radius` around the origin: `rings` latitude bands, `segments` longitudes,
/// triangles CCW from outside, uvs u = longitude (0 at -z, 0.5 at +z... see below), v = 0 at the
/// north pole (image convention). A seam column of duplicated vertices keeps the uvs continuous.
/// u = 0.5 + atan2(x, z) / (2 pi): the +x half of the sphere has u > 0.5. The poles are rows of
/// coincident vertices; sphere_pole() tells them apart (the last copy of each pole is only in
/// degenerate triangles, so it has no normal of its own).
inline Mesh uv_sphere(float radius = 1.0f, int rings = 24, int segments = 48) {
    Mesh mesh;
    const int columns = segments + 1;
    mesh.vertices.resize((rings + 1) * columns, 3);
    mesh.uvs.resize(mesh.vertices.rows(), 2);
    for (int r = 0; r <= rings; ++r) {
        const double v = static_cast<double>(r) / rings;
        const double polar = v * std::numbers::pi;  // 0 at +y (north pole)
        for (int s = 0; s <= segments; ++s) {
            const double u = static_cast<double>(s) / segments;
            const double azimuth = (u - 0.5) * 2.0 * std::numbers::pi;  // atan2(x, z)
            const int i = r * columns + s;
            mesh.vertices.row(i) << static_cast<float>(radius * std::sin(polar) *
                                                       std::sin(azimuth)),
                static_cast<float>(radius * std::cos(polar)),
                static_cast<float>(radius * std::sin(polar) * std::cos(azimuth));
            mesh.uvs.row(i) << static_cast<float>(u), static_cast<float>(v);
        }
    }
    mesh.triangles.resize(2 * rings * segments, 3);
    int f = 0;
    for (int r = 0; r < rings; ++r) {
        for (int s = 0; s < segments; ++s) {
            const int i00 = r * columns + s, i01 = i00 + 1;
            const int i10 = i00 + columns, i11 = i10 + 1;
            // Going down (r+1) and east (s+1) from outside: (i00, i10, i11) is CCW.
            mesh.triangles.row(f++) << i00, i10, i11;
            mesh.triangles.row(f++) << i00, i11, i01;
        }
    }
    return mesh;
}

/// True for the vertices of uv_sphere(radius, rings, segments) that sit on a pole.
inline bool sphere_pole(Eigen::Index vertex, int rings, int segments) {
    return vertex <= segments || vertex >= static_cast<Eigen::Index>(rings) * (segments + 1);
}

/// An axis-aligned cube [-h, h]^3, 8 vertices, 12 triangles CCW from outside.
inline Mesh cube(float h = 1.0f) {
    Mesh mesh;
    mesh.vertices.resize(8, 3);
    for (int i = 0; i < 8; ++i) {
        mesh.vertices.row(i) << (i & 1 ? h : -h), (i & 2 ? h : -h), (i & 4 ? h : -h);
    }
    mesh.triangles.resize(12, 3);
    mesh.triangles << 0, 2, 3, 0, 3, 1,  // z = -h (normal -z)
        4, 5, 7, 4, 7, 6,                // z = +h
        0, 1, 5, 0, 5, 4,                // y = -h
        2, 6, 7, 2, 7, 3,                // y = +h
        0, 4, 6, 0, 6, 2,                // x = -h
        1, 3, 7, 1, 7, 5;                // x = +h
    return mesh;
}

/// A `columns` x `rows` grid of vertices in the plane z = 0 over [-1, 1]^2 with jittered
/// interior points, triangles CCW seen from +z, uvs (x, y) -> ((x + 1) / 2, (1 - y) / 2).
/// Triangles of an n x n vertex grid whose vertex y * n + x has v growing with y (rows from the
/// top of the texture down): 2 (n - 1)^2 rows, counter-clockwise seen from +z when model y
/// decreases with the row.
inline MatrixX3i grid_triangles(int n) {
    MatrixX3i triangles(2 * (n - 1) * (n - 1), 3);
    int f = 0;
    for (int y = 0; y + 1 < n; ++y) {
        for (int x = 0; x + 1 < n; ++x) {
            const int i = y * n + x;
            triangles.row(f++) << i, i + n, i + 1;
            triangles.row(f++) << i + 1, i + n, i + n + 1;
        }
    }
    return triangles;
}

inline Mesh jittered_grid(int columns, int rows, unsigned seed, float jitter = 0.3f) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> d(-jitter, jitter);
    Mesh mesh;
    mesh.vertices.resize(columns * rows, 3);
    mesh.uvs.resize(columns * rows, 2);
    const float dx = 2.0f / (columns - 1), dy = 2.0f / (rows - 1);
    for (int r = 0; r < rows; ++r) {
        for (int c = 0; c < columns; ++c) {
            float x = -1.0f + c * dx, y = -1.0f + r * dy;
            if (r > 0 && r < rows - 1 && c > 0 && c < columns - 1) {
                x += d(rng) * dx;
                y += d(rng) * dy;
            }
            mesh.vertices.row(r * columns + c) << x, y, 0.0f;
            mesh.uvs.row(r * columns + c) << (x + 1.0f) / 2.0f, (1.0f - y) / 2.0f;
        }
    }
    mesh.triangles.resize(2 * (columns - 1) * (rows - 1), 3);
    int f = 0;
    for (int r = 0; r + 1 < rows; ++r) {
        for (int c = 0; c + 1 < columns; ++c) {
            const int i00 = r * columns + c, i01 = i00 + 1, i10 = i00 + columns, i11 = i10 + 1;
            mesh.triangles.row(f++) << i00, i01, i11;  // y grows with r: CCW from +z
            mesh.triangles.row(f++) << i00, i11, i10;
        }
    }
    return mesh;
}

/// A random triangle soup-like mesh: `vertex_count` random points and `triangle_count` random
/// triangles over them (distinct corners), for checks against a reference implementation and
/// for benchmarks sized like the models.
inline Mesh random_mesh(int vertex_count, int triangle_count, unsigned seed) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> coordinate(-100.0f, 100.0f);
    std::uniform_int_distribution<int> index(0, vertex_count - 1);
    Mesh mesh;
    mesh.vertices.resize(vertex_count, 3);
    for (Eigen::Index i = 0; i < mesh.vertices.size(); ++i)
        mesh.vertices.data()[i] = coordinate(rng);
    mesh.triangles.resize(triangle_count, 3);
    for (int f = 0; f < triangle_count; ++f) {
        int a = index(rng), b = index(rng), c = index(rng);
        while (b == a)
            b = index(rng);
        while (c == a || c == b)
            c = index(rng);
        mesh.triangles.row(f) << a, b, c;
    }
    return mesh;
}

}  // namespace facetween::test
