#pragma once
// The scene every input of the scene fuzzer starts from, and the files it may replace (shared by
// scene_fuzzer.cpp and make_seeds.cpp).

#include <array>

#include "facetween/io/scene.hpp"

namespace facetween::fuzz {

inline constexpr std::array<const char*, 6> scene_files{
    "scene.json", "a.bin", "b.bin", "triangles.bin", "uvs.bin", "mouth_cap.bin"};

/// A small valid scene, the one every input starts from.
inline io::Scene tiny_scene() {
    io::Scene s;
    s.a.resize(4, 3);
    s.a << 0, 0, 0, 1, 0, 0, 0, 1, 0, 1, 1, 0.2f;
    s.b = s.a * 1.1f;
    s.triangles.resize(2, 3);
    s.triangles << 0, 1, 2, 1, 3, 2;
    s.mouth_cap.resize(1, 3);
    s.mouth_cap << 0, 3, 2;
    s.uvs.resize(4, 2);
    s.uvs << 0, 1, 1, 1, 0, 0, 1, 0;
    s.texture_a = Image(8, 8, 3, 90);
    s.texture_b = Image(8, 8, 3, 160);
    s.uv_landmarks_a = {{0.2f, 0.2f}, {0.8f, 0.3f}, {0.5f, 0.8f}};
    s.uv_landmarks_b = {{0.25f, 0.2f}, {0.75f, 0.35f}, {0.5f, 0.7f}};
    s.framing.radius = 1.5f;
    return s;
}

}  // namespace facetween::fuzz
