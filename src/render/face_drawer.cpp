#include "facetween/render/face_drawer.hpp"

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "gl.hpp"

namespace facetween::render {
namespace {

using detail::check_gl;

// Both shaders are compiled once per shading with MODE defined first (0 photo, 1 relit,
// 2 studio): llvmpipe runs every branch of a uniform-dependent if, so one program holding all
// three paths cost each the work of all.
//
// mode 1 (relit): the albedo (sRGB texture, decoded) times each photo's SH irradiance at the
// normal in that photo's camera frame, floored as texture/light.cpp floors it and mixed with t.
// Second-order SH is a quadratic in the normal, so it is evaluated per vertex (for the normal
// and its opposite, the back faces') and interpolated: ~3500 evaluations a frame instead of one
// per fragment.
constexpr const char* vertex_shader_body = R"(
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 normal;
layout(location = 2) in vec2 uv;
uniform mat4 clip_from_model;
uniform mat4 view_from_model;
out vec3 view_normal;
out vec2 texture_uv;
#if MODE == 1
uniform vec3 sh_a[9];
uniform vec3 sh_b[9];
uniform mat3 frame_a;
uniform mat3 frame_b;
uniform float light_mix;
uniform float light_floor;
out vec3 front_light;
out vec3 back_light;
vec3 irradiance(vec3 sh[9], vec3 n) {
    return sh[0] * 0.282095 + sh[1] * (0.488603 * n.y) + sh[2] * (0.488603 * n.z) +
           sh[3] * (0.488603 * n.x) + sh[4] * (1.092548 * n.x * n.y) +
           sh[5] * (1.092548 * n.y * n.z) + sh[6] * (0.315392 * (3.0 * n.z * n.z - 1.0)) +
           sh[7] * (1.092548 * n.x * n.z) + sh[8] * (0.546274 * (n.x * n.x - n.y * n.y));
}
vec3 mixed_light(vec3 m) {
    return mix(max(irradiance(sh_a, frame_a * m), vec3(light_floor)),
               max(irradiance(sh_b, frame_b * m), vec3(light_floor)), light_mix);
}
#endif
void main() {
    // view_from_model is a rotation plus a translation, so it also transforms normals.
    view_normal = mat3(view_from_model) * normal;
    texture_uv = uv;
#if MODE == 1
    vec3 m = normalize(normal);
    front_light = mixed_light(m);
    back_light = mixed_light(-m);
#endif
    gl_Position = clip_from_model * vec4(position, 1.0);
}
)";

// Per fragment (paper: Results: Phong). The camera is orthographic, so the direction to the eye
// is +z everywhere in view space. Back faces (inside the open face mesh) are lit as if turned
// towards the camera. mode 0 (photo): the texture under Phong. mode 1 (relit): the albedo times
// the interpolated light of the vertex shader. mode 2 (studio): the albedo under a key light
// with a wrapped diffuse, a fill, a sky ambient and a Fresnel-weighted soft specular.
constexpr const char* fragment_shader_body = R"(
in vec3 view_normal;
in vec2 texture_uv;
uniform sampler2D diffuse_texture;
uniform vec3 light_direction;  // unit length (draw normalises it)
uniform vec4 material;  // ambient, diffuse, specular, shininess
#if MODE == 1
in vec3 front_light;
in vec3 back_light;
#endif
out vec4 colour;
// sRGB's curves as polynomials (decode in c, encode in the fourth root of the linear value),
// fitted for relative error: within 0.05 % and 0.005 % of the exact curves, and a frame's codes
// within 1 of theirs. llvmpipe evaluates each pow as a log2 and an exp2 per component, which
// made the two conversions a quarter of a relit frame's time (docs/BENCHMARKS.md).
vec3 decode(vec3 c) {
    vec3 p = ((((((-0.106449639 * c + 0.370045466) * c - 0.58319318) * c + 0.788734401) * c +
                0.495143955) * c + 0.0347072153) * c + 0.000867439248);
    return mix(c / 12.92, p, step(0.04045, c));
}
vec3 encode(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    vec3 r = sqrt(sqrt(c));
    vec3 p = ((((-0.0863810722 * r + 0.341924841) * r - 0.634584376) * r + 1.28472829) * r +
              0.154965283) * r - 0.0607035094;
    return mix(12.92 * c, p, step(0.0031308, c));
}
void main() {
    vec3 base = texture(diffuse_texture, texture_uv).rgb;
#if MODE == 1
    vec3 e = gl_FrontFacing ? front_light : back_light;
    colour = vec4(encode(decode(base) * e), 1.0);
#else
    vec3 n = normalize(view_normal);
    if (!gl_FrontFacing)
        n = -n;
    vec3 l = light_direction;
#if MODE == 2
    vec3 albedo = decode(base);
    float wrap = 0.35;
    float key = max(dot(n, l) + wrap, 0.0) / (1.0 + wrap);
    vec3 fill_direction = normalize(vec3(-l.x, 0.2, 0.8));
    float fill = max(dot(n, fill_direction), 0.0);
    float sky = 0.5 + 0.5 * n.y;
    // Warmer where the key light wraps (light scattered under the skin comes out reddened).
    vec3 scatter = mix(vec3(1.0, 0.55, 0.45), vec3(1.0), smoothstep(0.0, 0.6, dot(n, l)));
    vec3 diffuse = albedo * (0.72 * key * mix(scatter, vec3(1.0), 0.6) + 0.16 * fill +
                             vec3(0.08 + 0.06 * sky));
    vec3 h = normalize(l + vec3(0.0, 0.0, 1.0));
    // The fixed powers (5 and 28) as products: a pow is a log2 and an exp2 on llvmpipe.
    float f = 1.0 - max(n.z, 0.0), f2 = f * f;
    float fresnel = 0.028 + 0.972 * (f2 * f2 * f);
    float c1 = max(dot(n, h), 0.0), c4 = (c1 * c1) * (c1 * c1), c8 = c4 * c4;
    float specular = fresnel * (c8 * c8 * c8 * c4) * max(dot(n, l), 0.0) * 1.2;
    // A soft shoulder instead of clipping: highlights roll off.
    vec3 c = diffuse + vec3(specular);
    colour = vec4(encode(c / (1.0 + 0.25 * c)), 1.0);
#else
    float lambert = max(dot(n, l), 0.0);
    vec3 r = reflect(-l, n);
    float highlight = lambert > 0.0 ? pow(max(r.z, 0.0), material.w) : 0.0;
    colour = vec4(base * (material.x + material.y * lambert) + vec3(material.z * highlight), 1.0);
#endif
#endif
}
)";

/// The info log of a shader (or program) whose `status` query is not GL_TRUE, after deleting
/// it; nothing when the status is GL_TRUE.
template <typename GetIv, typename GetLog, typename Delete>
std::optional<std::string> failure_log(GLuint object, GLenum status, GetIv get_iv, GetLog get_log,
                                       Delete destroy) {
    GLint ok = GL_FALSE;
    get_iv(object, status, &ok);
    if (ok == GL_TRUE)
        return std::nullopt;
    char log[1024] = {};
    get_log(object, sizeof log, nullptr, log);
    destroy(object);
    return std::string(log);
}

GLuint compile(GLenum type, const std::string& source) {
    const GLuint shader = glCreateShader(type);
    const char* text = source.c_str();
    glShaderSource(shader, 1, &text, nullptr);
    glCompileShader(shader);
    if (const auto log = failure_log(shader, GL_COMPILE_STATUS, glGetShaderiv, glGetShaderInfoLog,
                                     glDeleteShader)) {
        fail(ErrorKind::internal, "the {} shader does not compile: {}",
             type == GL_VERTEX_SHADER ? "vertex" : "fragment", *log);
    }
    return shader;
}

static_assert(static_cast<int>(Shading::photo) == 0 && static_cast<int>(Shading::relit) == 1 &&
                  static_cast<int>(Shading::studio) == 2,
              "the fragment shader's MODE numbers the shadings so");

/// The program of one shading: the shaders' text with MODE set to the shading's number.
GLuint link_program(Shading shading) {
    const std::string header =
        "#version 330 core\n#define MODE " + std::to_string(static_cast<int>(shading)) + "\n";
    const GLuint vertex = compile(GL_VERTEX_SHADER, header + vertex_shader_body);
    GLuint fragment = 0;
    try {
        fragment = compile(GL_FRAGMENT_SHADER, header + fragment_shader_body);
    } catch (...) {
        glDeleteShader(vertex);
        throw;
    }
    const GLuint program = glCreateProgram();
    glAttachShader(program, vertex);
    glAttachShader(program, fragment);
    glLinkProgram(program);
    glDeleteShader(vertex);
    glDeleteShader(fragment);
    if (const auto log = failure_log(program, GL_LINK_STATUS, glGetProgramiv, glGetProgramInfoLog,
                                     glDeleteProgram)) {
        fail(ErrorKind::internal, "the face's shader program does not link: {}", *log);
    }
    return program;
}

/// One mipmap level down: the (w / 2) x (h / 2) result (at least 1 x 1) of `src` (w x h x c
/// bytes), each texel the mean of its 2 x 2 block (OpenCV's area resampling, which has a fast
/// path for exact halving).
void halve(const std::uint8_t* src, int w, int h, int c, std::vector<std::uint8_t>& dst, int& dw,
           int& dh) {
    dw = std::max(1, w / 2);
    dh = std::max(1, h / 2);
    dst.resize(static_cast<std::size_t>(dw) * dh * c);
    const cv::Mat in(h, w, CV_8UC(c), const_cast<std::uint8_t*>(src));
    cv::Mat out(dh, dw, CV_8UC(c), dst.data());
    cv::resize(in, out, out.size(), 0, 0, cv::INTER_AREA);
}

GLenum format_of(int channels) {
    switch (channels) {
        case 1:
            return GL_RED;
        case 3:
            return GL_RGB;
        default:
            return GL_RGBA;
    }
}

}  // namespace

FaceDrawer::FaceDrawer() {
    // The photo shading's program now, so a context that cannot compile it fails here; the
    // others when first drawn.
    program(Shading::photo);
    glGenVertexArrays(1, &vertex_array_);
    glGenBuffers(1, &dynamic_buffer_);
    glGenBuffers(1, &uv_buffer_);
    glGenBuffers(1, &index_buffer_);
    glGenTextures(1, &texture_);

    Image white(1, 1, 3, 255);
    set_texture(white, false);
    check_gl("creating the face drawer");
}

FaceDrawer::~FaceDrawer() {
    glDeleteTextures(1, &texture_);
    glDeleteBuffers(1, &index_buffer_);
    glDeleteBuffers(1, &uv_buffer_);
    glDeleteBuffers(1, &dynamic_buffer_);
    glDeleteVertexArrays(1, &vertex_array_);
    for (const Program& p : programs_) {
        if (p.id != 0)
            glDeleteProgram(p.id);
    }
}

const FaceDrawer::Program& FaceDrawer::program(Shading shading) {
    Program& p = programs_.at(static_cast<std::size_t>(shading));
    if (p.id != 0)
        return p;
    const GLuint id = link_program(shading);
    p.id = id;
    p.clip_from_model = glGetUniformLocation(id, "clip_from_model");
    p.view_from_model = glGetUniformLocation(id, "view_from_model");
    p.light = glGetUniformLocation(id, "light_direction");
    p.material = glGetUniformLocation(id, "material");
    p.texture = glGetUniformLocation(id, "diffuse_texture");
    p.sh[0] = glGetUniformLocation(id, "sh_a");
    p.sh[1] = glGetUniformLocation(id, "sh_b");
    p.frame[0] = glGetUniformLocation(id, "frame_a");
    p.frame[1] = glGetUniformLocation(id, "frame_b");
    p.mix = glGetUniformLocation(id, "light_mix");
    p.floor = glGetUniformLocation(id, "light_floor");
    return p;
}

void FaceDrawer::set_topology(const MatrixX3i& triangles, const MatrixX2f& uvs) {
    Eigen::Index vertex_count = uvs.rows();
    if (uvs.rows() == 0) {
        vertex_count = triangles.size() > 0 ? triangles.maxCoeff() + 1 : 0;
    }
    const int* index = triangles.data();
    for (Eigen::Index i = 0; i < triangles.size(); ++i) {
        if (index[i] < 0 || index[i] >= vertex_count) {
            fail(ErrorKind::internal,
                 "set_topology: triangle {} uses vertex {} but there are {} uvs", i / 3, index[i],
                 vertex_count);
        }
    }
    if (!uvs.allFinite())
        fail(ErrorKind::internal, "set_topology: a uv is not finite");

    glBindVertexArray(vertex_array_);
    glBindBuffer(GL_ARRAY_BUFFER, dynamic_buffer_);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertex_count * 6 * sizeof(float)),
                 nullptr, GL_DYNAMIC_DRAW);
    glVertexAttribPointer(0, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float), nullptr);
    glVertexAttribPointer(1, 3, GL_FLOAT, GL_FALSE, 3 * sizeof(float),
                          reinterpret_cast<const void*>(vertex_count * 3 * sizeof(float)));
    glEnableVertexAttribArray(0);
    glEnableVertexAttribArray(1);

    if (uvs.rows() > 0) {
        glBindBuffer(GL_ARRAY_BUFFER, uv_buffer_);
        glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(uvs.size() * sizeof(float)),
                     uvs.data(), GL_STATIC_DRAW);
        glVertexAttribPointer(2, 2, GL_FLOAT, GL_FALSE, 2 * sizeof(float), nullptr);
        glEnableVertexAttribArray(2);
    } else {
        glDisableVertexAttribArray(2);
        glVertexAttrib2f(2, 0.5f, 0.5f);
    }
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, index_buffer_);
    glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(triangles.size() * sizeof(int)),
                 triangles.data(), GL_STATIC_DRAW);
    glBindVertexArray(0);
    glBindBuffer(GL_ARRAY_BUFFER, 0);
    check_gl("set_topology");
    vertex_count_ = vertex_count;
    index_count_ = triangles.size();
}

void FaceDrawer::set_texture(const Image& texture, bool mipmaps) {
    if (texture.empty() ||
        (texture.channels != 1 && texture.channels != 3 && texture.channels != 4) ||
        texture.pixels.size() != static_cast<std::size_t>(texture.width) * texture.height *
                                     static_cast<std::size_t>(texture.channels)) {
        fail(ErrorKind::internal, "set_texture: {} x {} x {} is not a valid texture image",
             texture.width, texture.height, texture.channels);
    }
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, texture_);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    const GLenum format = format_of(texture.channels);
    // Rows go up top first: GL's t = 0 is then the image's top row, which is what uvs in the
    // image convention (v = 0 at the top) sample with texture(uv) directly.
    if (texture.width == texture_width_ && texture.height == texture_height_ &&
        texture.channels == texture_channels_) {
        glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, texture.width, texture.height, format,
                        GL_UNSIGNED_BYTE, texture.pixels.data());
    } else {
        glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, texture.width, texture.height, 0, format,
                     GL_UNSIGNED_BYTE, texture.pixels.data());
        if (texture.channels == 1) {
            const GLint grey[] = {GL_RED, GL_RED, GL_RED, GL_ONE};
            glTexParameteriv(GL_TEXTURE_2D, GL_TEXTURE_SWIZZLE_RGBA, grey);
        } else {
            const GLint identity[] = {GL_RED, GL_GREEN, GL_BLUE, GL_ALPHA};
            glTexParameteriv(GL_TEXTURE_2D, GL_TEXTURE_SWIZZLE_RGBA, identity);
        }
        texture_width_ = texture.width;
        texture_height_ = texture.height;
        texture_channels_ = texture.channels;
        texture_levels_ = 0;
    }
    if (mipmaps) {
        // Level k + 1 from level k until 1 x 1; the first upload of a size allocates them.
        const bool allocate = texture_levels_ == 0;
        const std::uint8_t* level = texture.pixels.data();
        int w = texture.width, h = texture.height, level_count = 0;
        std::vector<std::uint8_t>* scratch[2] = {&mip_a_, &mip_b_};
        while (w > 1 || h > 1) {
            std::vector<std::uint8_t>& next = *scratch[level_count % 2];
            int nw = 0, nh = 0;
            halve(level, w, h, texture.channels, next, nw, nh);
            ++level_count;
            if (allocate) {
                glTexImage2D(GL_TEXTURE_2D, level_count, GL_RGBA8, nw, nh, 0, format,
                             GL_UNSIGNED_BYTE, next.data());
            } else {
                glTexSubImage2D(GL_TEXTURE_2D, level_count, 0, 0, nw, nh, format, GL_UNSIGNED_BYTE,
                                next.data());
            }
            level = next.data();
            w = nw;
            h = nh;
        }
        texture_levels_ = level_count;
    }
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_BASE_LEVEL, 0);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAX_LEVEL, mipmaps ? texture_levels_ : 0);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER,
                    mipmaps ? GL_LINEAR_MIPMAP_LINEAR : GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    check_gl("set_texture");
}

void FaceDrawer::draw(const MatrixX3f& vertices, const MatrixX3f& normals,
                      const Eigen::Matrix4f& view_from_model, const Eigen::Matrix4f& clip_from_view,
                      const RenderOptions& shading, bool flipped_y, const PhotoLights* lights) {
    if (shading.shading == Shading::relit && !lights)
        fail(ErrorKind::internal, "draw: relit shading without the photos' lights");
    if (vertices.rows() != vertex_count_ || normals.rows() != vertex_count_) {
        fail(ErrorKind::internal, "draw: {} vertices and {} normals for a topology of {} vertices",
             vertices.rows(), normals.rows(), vertex_count_);
    }
    if (index_count_ == 0)
        return;
    const GLsizeiptr bytes = static_cast<GLsizeiptr>(vertex_count_ * 3 * sizeof(float));
    glBindBuffer(GL_ARRAY_BUFFER, dynamic_buffer_);
    glBufferSubData(GL_ARRAY_BUFFER, 0, bytes, vertices.data());
    glBufferSubData(GL_ARRAY_BUFFER, bytes, bytes, normals.data());

    const Eigen::Matrix4f clip_from_model = clip_from_view * view_from_model;
    const Eigen::Vector3f light = shading.light_direction.normalized();
    const Program& p = program(shading.shading);
    glUseProgram(p.id);
    // Eigen matrices are column-major, as GL expects. A uniform the shading does not use has
    // location -1, which GL ignores.
    glUniformMatrix4fv(p.clip_from_model, 1, GL_FALSE, clip_from_model.data());
    glUniformMatrix4fv(p.view_from_model, 1, GL_FALSE, view_from_model.data());
    glUniform3f(p.light, light.x(), light.y(), light.z());
    glUniform4f(p.material, shading.ambient, shading.diffuse, shading.specular, shading.shininess);
    glUniform1i(p.texture, 0);
    if (shading.shading == Shading::relit) {
        for (int i = 0; i < 2; ++i) {
            // Rows of 3 floats: the coefficient k of each channel.
            const Eigen::Matrix<float, 3, ShLight::count> sh =
                lights->lights[i].coefficients.transpose();
            glUniform3fv(p.sh[i], ShLight::count, sh.data());
            const Eigen::Matrix3f frame = lights->frames[i];  // column-major, as GL expects
            glUniformMatrix3fv(p.frame[i], 1, GL_FALSE, frame.data());
        }
        glUniform1f(p.mix, std::clamp(lights->mix, 0.0f, 1.0f));
        glUniform1f(p.floor, lights->floor);
    }
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, texture_);

    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LESS);
    glDisable(GL_CULL_FACE);
    glFrontFace(flipped_y ? GL_CW : GL_CCW);
    glBindVertexArray(vertex_array_);
    glDrawElements(GL_TRIANGLES, static_cast<GLsizei>(index_count_), GL_UNSIGNED_INT, nullptr);
    glBindVertexArray(0);
    check_gl("draw");
}

}  // namespace facetween::render
