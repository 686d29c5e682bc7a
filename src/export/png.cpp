#include "facetween/export/png.hpp"

#include "facetween/io/files.hpp"
#include "facetween/io/image_io.hpp"

namespace facetween::exporter {

std::vector<std::uint8_t> encode_png(const Image& image) {
    io::EncodeOptions options;
    options.png_compression = 1;
    return io::encode_image(image, "png", options);
}

void write_png(const std::filesystem::path& path, const Image& image) {
    io::write_file_atomic(path, encode_png(image));
}

}  // namespace facetween::exporter
