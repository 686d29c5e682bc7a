#pragma once
// Each photo's light, estimated from the fitted geometry and the texels the photo sees well, and
// divided out of its texture to give an albedo texture [goes beyond the paper, which bakes the
// photo's light into the texture and lights it again with Phong (its Discussion names this)].
// The two albedos are matched in exposure and white balance before fusion, so that what one photo
// fills for the other matches it; each photo's own light is then put back on the fused albedo for
// the "photo" shading.

#include <string>
#include <vector>

#include <Eigen/Core>

#include "facetween/core/camera.hpp"
#include "facetween/core/image.hpp"
#include "facetween/core/light.hpp"
#include "facetween/core/mesh.hpp"
#include "facetween/texture/extract.hpp"
#include "facetween/texture/uv_raster.hpp"

namespace facetween::texture {

/// How a photo's 8-bit values relate to the light that made them.
enum class Transfer {
    automatic,  ///< sRGB unless the pair is far better explained as linear (choose_transfer)
    srgb,       ///< the sRGB curve: phones, webcams and almost every camera and image file
    linear,     ///< values proportional to the light: machine-vision and scientific cameras (the
                ///< Yale face database's)
};
const char* transfer_name(Transfer transfer) noexcept;  ///< "auto", "srgb", "linear"
/// Throws Error(usage) for another name.
Transfer parse_transfer(const std::string& name);

struct LightOptions {
    /// Off: no light is estimated, the textures are fused as the photos show them (as before
    /// the light stage) and the scene carries no albedo.
    bool enabled = true;
    /// Texels seen with at least this confidence (cosine of the view angle x silhouette fade)
    /// take part in the estimate, 0.05..1.
    float min_confidence = 0.4f;
    /// Reweighting rounds of the robust fit (Cauchy weights on the luminance residual), 0..20:
    /// shadows that the light cannot explain (cast by the nose), specular highlights, brows,
    /// eyes, lips, hair and glasses end with small weights.
    int iterations = 6;
    /// Shading is clamped below at this fraction of the light's bright level before dividing it
    /// out (0.01..1), and a photo's samples count less in the fusion where its shading is below
    /// twice this (deep shadow: the other photo or the mirror know the albedo better).
    float shadow_floor = 0.12f;
    /// The shadows the face casts on itself under the distant light (the nose's on the cheek),
    /// from a depth map of the fitted mesh seen from the light: off, the light reaches every
    /// surface that faces it.
    bool cast_shadows = true;
    /// The photos' transfer curve (estimate_light, remove_light and apply_light read automatic
    /// as srgb; the pipeline resolves it per pair with choose_transfer).
    Transfer transfer = Transfer::automatic;
    /// Throws Error(usage) for a value out of range.
    void validate() const;
};

/// What estimate_light found in one photo.
struct LightEstimate {
    /// The light in linear RGB, camera frame of the photo, scaled so that the bright level (the
    /// 95th percentile of the shading over the samples) is 1 in each channel: the albedo is the
    /// photo's colour where the face is brightly lit, shadows lifted to it.
    ShLight light;
    /// The distant light's part of `light` (`light` less the ambient); zero when the light has
    /// no direction.
    ShLight direct;
    /// Per vertex of the fitted mesh, the fraction of the distant light that reaches it: 1 lit,
    /// 0 in the shadow another part of the face casts (LightOptions::cast_shadows); empty when
    /// every vertex is lit.
    std::vector<float> visibility;
    double shadowed = 0;  ///< fraction of the samples in a cast shadow (visibility below 0.5)
    Transfer transfer = Transfer::srgb;  ///< the transfer the photo was read with
    int samples = 0;                     ///< texels that took part
    double residual = 0;   ///< robust RMS of the fit's luminance residual, linear units
    double explained = 0;  ///< 1 - residual variance / luminance variance over the samples
};

/// Unit vertex normals of `fitted` (#V x 3, model space) turned into the camera frame of
/// `camera` (x right, y up, z towards the camera), the frame the light is estimated in.
MatrixX3f camera_normals(const Mesh& fitted, const PhotoCamera& camera);

/// Per vertex of `fitted`, the fraction of a distant light from `direction` (unit, the frame
/// of `camera`) that reaches it, from a depth map of the mesh seen from the light (256 cells
/// across the face, 3 x 3 cells averaged, so shadow edges are soft over about a millimetre): 0
/// where another part of the face is between the vertex and the light, 1 where nothing is.
std::vector<float> light_visibility(const Mesh& fitted, const PhotoCamera& camera,
                                    const Eigen::Vector3f& direction);

/// Estimates the light of one photo from its extracted texture and the fitted mesh's camera
/// normals (camera_normals): an ambient plus one distant light (direction searched, both
/// strengths >= 0), in second-order spherical harmonics, fitted to the linear luminance of the
/// well-seen texels under a constant albedo, robustly (see LightOptions); then, with
/// cast_shadows, the two strengths fitted again with the shadows the face casts under that
/// light, and where those shadows cover 2 % of the samples or more (a light from the side) the
/// direction refined with them: the eight directions 4 degrees around it are fitted the same way
/// and the one whose shadows explain the photo best is kept. The light is grey (one shape for the
/// three channels); the albedo keeps the photo's colour. Under Transfer::automatic the photo is
/// read as sRGB (a pair's transfer is chosen with choose_transfer). Throws Error(usage) for bad
/// options or sizes that disagree with `raster`; Error(input) when fewer than 500 texels are seen
/// well enough.
LightEstimate estimate_light(const ExtractedTexture& texture, const MatrixX3f& normals,
                             const Mesh& fitted, const PhotoCamera& camera, const UvRaster& raster,
                             const LightOptions& options = {});

/// Whether the estimated light comes from linear_transfer_min_angle_deg or more off the
/// camera's axis.
bool light_from_side(const LightEstimate& estimate) noexcept;

/// Whether a pair with these lights (estimated read as sRGB) may be read as linear: whether either
/// comes from the side. Only then does choose_transfer need the linear readings.
bool linear_reading_needed(const LightEstimate& srgb_a, const LightEstimate& srgb_b) noexcept;

/// The transfer of a pair of photos, from each photo's light estimated read as sRGB and read as
/// linear: linear when the light of at least one photo comes from linear_transfer_min_angle_deg
/// or more off the camera's axis (only a light well to the side spans the range of shading that
/// tells the curves apart; under a frontal light the comparison is noise) and the light model
/// explains the two photos' luminance better read as linear than as sRGB by more than
/// linear_transfer_margin (the sum of the linear readings' `explained` less the sum of the sRGB
/// readings'); sRGB otherwise. Measured on the shared photos:
/// the Yale lighting pairs (lights 60-80 degrees off the axis) gain 0.12-0.17 as linear; the
/// phone, webcam and web photos lose 0.01-0.30, or gain up to 0.21 under frontal lights (London
/// 025 and 042, 15-25 degrees).
inline constexpr double linear_transfer_margin = 0.06;
inline constexpr double linear_transfer_min_angle_deg = 45;
Transfer choose_transfer(const LightEstimate& srgb_a, const LightEstimate& srgb_b,
                         const LightEstimate& linear_a, const LightEstimate& linear_b) noexcept;

/// One photo's shading at every texel of the UV raster.
struct ShadingMap {
    /// Per texel (size x size, row-major), the light's luminance shading (estimate_light's lights
    /// are grey), cast shadows included, evaluated at the vertices and blended across each
    /// triangle, clamped below at LightOptions::shadow_floor; 0 outside the face.
    std::vector<float> shading;
    /// Per texel, the distant light's visibility (LightEstimate::visibility blended); empty when
    /// the estimate has none.
    std::vector<float> visibility;
};

/// The shading map of `estimate` (second-order SH at each texel's normal, the blend of the
/// camera-frame vertex `normals`; the ambient plus the distant light times its visibility).
/// Throws Error(usage) for sizes that disagree.
ShadingMap shading_map(const LightEstimate& estimate, const MatrixX3f& normals, const Mesh& fitted,
                       const UvRaster& raster, const LightOptions& options = {});

/// The albedo of one photo's texture: its linear colour (read with options.transfer) divided by
/// the map's shading, sRGB-encoded; the confidence is the texture's, less where the shading is
/// below twice options.shadow_floor and in the map's cast shadows, down to a fifth. Texels the
/// photo does not see stay black with confidence 0. `gain` (per channel) multiplies the albedo
/// (see match_albedo).
ExtractedTexture remove_light(const ExtractedTexture& texture, const ShadingMap& map,
                              const UvRaster& raster, const LightOptions& options = {},
                              const Eigen::Vector3f& gain = Eigen::Vector3f::Ones());

/// The per-channel gain that brings albedo `b` to the exposure and white balance of albedo `a`
/// over the texels both see with confidence at least `min_confidence`: the median of the linear
/// ratios a / b. (1, 1, 1) when fewer than 500 texels are shared.
Eigen::Vector3f match_albedo(const ExtractedTexture& a, const ExtractedTexture& b,
                             const UvRaster& raster, float min_confidence = 0.5f);

/// Multiplies an sRGB albedo's linear colour by `gain` per channel (by table; clamped at 1).
void scale_albedo(Image& albedo, const Eigen::Vector3f& gain);

/// Puts a light back on an albedo texture (every face texel): linear albedo x `scale` (per
/// channel) x the map's shading, encoded with options.transfer; texels outside the face keep the
/// albedo's colour. The inverse of remove_light where the photo saw the face (with `scale` the
/// inverse of its gain).
Image apply_light(const Image& albedo, const ShadingMap& map, const UvRaster& raster,
                  const LightOptions& options = {},
                  const Eigen::Vector3f& scale = Eigen::Vector3f::Ones());

}  // namespace facetween::texture
