// JPEG writing through libjpeg (the library that reads the photos), its errors turned into ours
// and never printed.
#include "jpeg_encoder.hpp"

#include <algorithm>
#include <csetjmp>
#include <cstdio>
#include <cstdlib>

#include <jpeglib.h>

#include "facetween/core/error.hpp"

namespace facetween::io::detail {
namespace {

struct Errors {
    jpeg_error_mgr manager;  ///< first: libjpeg hands callbacks a pointer to it
    std::jmp_buf jump;
    char message[JMSG_LENGTH_MAX];
};

void on_error(j_common_ptr cinfo) {
    auto* errors = reinterpret_cast<Errors*>(cinfo->err);
    (*cinfo->err->format_message)(cinfo, errors->message);
    std::longjmp(errors->jump, 1);
}

void on_output(j_common_ptr) {}  // never print

/// The whole compression; false when libjpeg failed (errors->message says why). Holds nothing
/// with a destructor, since libjpeg's errors leave it by longjmp.
bool compress_guarded(jpeg_compress_struct* cinfo, Errors* errors, const Image* image, int quality,
                      unsigned char** out, unsigned long* size) {
    if (setjmp(errors->jump))
        return false;
    jpeg_create_compress(cinfo);
    jpeg_mem_dest(cinfo, out, size);
    cinfo->image_width = JDIMENSION(image->width);
    cinfo->image_height = JDIMENSION(image->height);
    cinfo->input_components = image->channels;
    cinfo->in_color_space = image->channels == 1 ? JCS_GRAYSCALE : JCS_RGB;
    jpeg_set_defaults(cinfo);
    jpeg_set_quality(cinfo, quality, TRUE);
    jpeg_start_compress(cinfo, TRUE);
    while (cinfo->next_scanline < cinfo->image_height) {
        JSAMPROW row = const_cast<JSAMPROW>(image->at(0, int(cinfo->next_scanline)));
        jpeg_write_scanlines(cinfo, &row, 1);
    }
    jpeg_finish_compress(cinfo);
    return true;
}

}  // namespace

std::vector<std::uint8_t> encode_jpeg(const Image& image, int quality) {
    if (image.empty() || (image.channels != 1 && image.channels != 3) ||
        image.pixels.size() != image.row_stride() * std::size_t(image.height))
        fail(ErrorKind::internal, "cannot write a {} x {} image with {} channels as JPEG",
             image.width, image.height, image.channels);
    Errors errors{};
    jpeg_compress_struct cinfo{};
    cinfo.err = jpeg_std_error(&errors.manager);
    errors.manager.error_exit = on_error;
    errors.manager.output_message = on_output;
    unsigned char* out = nullptr;
    unsigned long size = 0;
    const bool ok =
        compress_guarded(&cinfo, &errors, &image, std::clamp(quality, 1, 100), &out, &size);
    jpeg_destroy_compress(&cinfo);
    std::vector<std::uint8_t> bytes;
    if (ok)
        bytes.assign(out, out + size);
    std::free(out);
    if (!ok)
        fail(ErrorKind::internal, "encoding a {} x {} image as JPEG failed: {}", image.width,
             image.height, errors.message);
    return bytes;
}

}  // namespace facetween::io::detail
