#pragma once
// PNG encoding tuned for the export stage's many large images (key-frame textures, the sheet,
// the GLB's texture): zlib level 1 with the run-length strategy, which on rendered and
// photographic content is about twice as fast as io::save_image's level 3 and about 10% smaller
// (docs/BENCHMARKS.md, "Export and the whole job").

#include <cstdint>
#include <filesystem>
#include <vector>

#include "facetween/core/image.hpp"

namespace facetween::exporter {

/// PNG bytes of a grey, RGB or RGBA image. Throws Error(internal) for an empty image or another
/// channel count.
std::vector<std::uint8_t> encode_png(const Image& image);

/// Writes encode_png(image) to `path` atomically; Error(output) naming `path` on failure.
void write_png(const std::filesystem::path& path, const Image& image);

}  // namespace facetween::exporter
