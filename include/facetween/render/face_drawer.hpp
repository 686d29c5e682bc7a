#pragma once
// Drawing a textured, Phong-shaded face mesh with whatever OpenGL 3.3 core context is current:
// the offscreen Renderer (EGL) and an interactive window (GLFW) share this code.

#include <array>
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/geometry.hpp"
#include "facetween/core/image.hpp"
#include "facetween/render/options.hpp"

namespace facetween::render {

/// The GL objects of one face: shader program, vertex arrays, index buffer, texture. Every
/// member function, the constructor and the destructor need the same OpenGL 3.3 core context
/// current on the calling thread. Not copyable.
class FaceDrawer {
public:
    /// Compiles the photo shading's program (each other shading's on its first draw) and creates
    /// the buffers, with a 1 x 1 white texture.
    /// Throws Error(internal) with the GL's compile or link log when they fail.
    FaceDrawer();
    ~FaceDrawer();
    FaceDrawer(const FaceDrawer&) = delete;
    FaceDrawer& operator=(const FaceDrawer&) = delete;

    /// Uploads the topology once per model: triangles #F x 3 (0-based), uvs #V x 2 in image
    /// convention (v = 0 at the top row of the texture) or empty (untextured). Throws
    /// Error(internal) for an index outside [0, #V) or uvs with the wrong row count (#V is
    /// uvs.rows(), or the largest index + 1 when uvs is empty).
    void set_topology(const MatrixX3i& triangles, const MatrixX2f& uvs);

    /// Uploads the texture (1, 3 or 4 channels, rows top first as in Image), reusing the GL
    /// texture object; a texture of the same size costs one sub-image upload per level. With
    /// `mipmaps` the levels below are 2 x 2 box averages made here on the CPU (llvmpipe's
    /// glGenerateMipmap costs several times as much). Throws Error(internal) for an empty image
    /// or another channel count.
    void set_texture(const Image& texture, bool mipmaps = true);

    /// Draws vertices and normals (#V x 3 each, model units / unit vectors) into the current
    /// framebuffer and viewport, with the depth test on. The caller clears. `flipped_y` says
    /// clip_from_view turns the picture upside down (front faces are then clockwise). `lights`
    /// is needed for Shading::relit (the texture is then the albedo; for studio too).
    /// Throws Error(internal) when the row counts do not match the topology, or for relit
    /// shading without lights.
    void draw(const MatrixX3f& vertices, const MatrixX3f& normals,
              const Eigen::Matrix4f& view_from_model, const Eigen::Matrix4f& clip_from_view,
              const RenderOptions& shading, bool flipped_y = false,
              const PhotoLights* lights = nullptr);

    Eigen::Index vertex_count() const noexcept { return vertex_count_; }

private:
    /// One shading's shader program and its uniforms' locations (-1: not in this program).
    struct Program {
        unsigned id = 0;
        int clip_from_model = -1, view_from_model = -1, light = -1, material = -1, texture = -1;
        int sh[2] = {-1, -1}, frame[2] = {-1, -1}, mix = -1, floor = -1;
    };

    /// The program of `shading`, linked on first use.
    const Program& program(Shading shading);

    std::array<Program, 3> programs_{};  // by Shading
    unsigned vertex_array_ = 0;
    unsigned dynamic_buffer_ = 0;  // positions then normals, rewritten per frame
    unsigned uv_buffer_ = 0;
    unsigned index_buffer_ = 0;
    unsigned texture_ = 0;
    int texture_width_ = 0, texture_height_ = 0, texture_channels_ = 0;
    int texture_levels_ = 0;                   // mipmap levels allocated below level 0
    std::vector<std::uint8_t> mip_a_, mip_b_;  // scratch for the CPU mipmap chain
    Eigen::Index vertex_count_ = 0;
    Eigen::Index index_count_ = 0;
};

}  // namespace facetween::render
