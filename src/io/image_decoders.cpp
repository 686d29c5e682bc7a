#include "image_decoders.hpp"

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <csetjmp>
#include <cstdarg>
#include <cstdio>
#include <cstring>
#include <memory>

#include <gif_lib.h>
#include <jpeglib.h>
#include <png.h>
#include <tiffio.h>
#include <webp/decode.h>

// jerror.h after jpeglib.h: the message codes, to tell "the data ended early" from other warnings.
#include <jerror.h>

// libjpeg and libpng report a fatal error by calling a function that must not return; here it
// longjmps back to a setjmp in one of the *_guarded functions below. Those functions are written
// as plain C: no object with a destructor lives in their frames (or in the callbacks), so the
// jump skips no C++ cleanup. Everything they write into is allocated by their callers.

namespace facetween::io::detail {

void truncated(const std::string& name, ImageFormat format, std::uint64_t size, const char* what) {
    fail(ErrorKind::input, "{} is a truncated {} file ({} bytes; {})", name, format_name(format),
         size, what);
}

namespace {

/// A library's message as the detail of ours: first letter lower-case, no trailing full stop
/// or newline.
std::string as_detail(std::string text) {
    while (!text.empty() && (text.back() == '\n' || text.back() == '.' || text.back() == ' '))
        text.pop_back();
    if (text.size() > 1 && text[0] >= 'A' && text[0] <= 'Z' && !(text[1] >= 'A' && text[1] <= 'Z'))
        text[0] = static_cast<char>(text[0] - 'A' + 'a');
    return text;
}

/// Appends `warning` unless it is there already; at most a few per file.
void add_warning(std::vector<std::string>& warnings, std::string warning) {
    constexpr std::size_t max_warnings = 4;
    if (warnings.size() < max_warnings &&
        std::find(warnings.begin(), warnings.end(), warning) == warnings.end())
        warnings.push_back(std::move(warning));
}

}  // namespace

// ---- ByteSource ------------------------------------------------------------------------------

bool ByteSource::refill() {
    if (fd_ < 0 || !error_.empty())
        return false;
    for (;;) {
        const ssize_t n = ::read(fd_, buffer_.data(), buffer_.size());
        if (n < 0 && errno == EINTR)
            continue;
        if (n < 0) {
            error_ = std::strerror(errno);
            return false;
        }
        begin_ = 0;
        end_ = static_cast<std::size_t>(n);
        return n > 0;
    }
}

std::size_t ByteSource::read(std::uint8_t* out, std::size_t size) {
    std::size_t done = 0;
    if (fd_ < 0) {
        done = std::min(size, memory_.size() - static_cast<std::size_t>(offset_));
        if (out && done)
            std::memcpy(out, memory_.data() + offset_, done);
        offset_ += done;
        return done;
    }
    while (done < size) {
        if (begin_ == end_ && !refill())
            break;
        const std::size_t n = std::min(size - done, end_ - begin_);
        if (out)
            std::memcpy(out + done, buffer_.data() + begin_, n);
        begin_ += n;
        done += n;
    }
    offset_ += done;
    return done;
}

int ByteSource::get() {
    std::uint8_t byte = 0;
    return read(&byte, 1) == 1 ? byte : -1;
}

// ---- GIF -------------------------------------------------------------------------------------

namespace {

constexpr ImageFormat gif = ImageFormat::gif;

[[noreturn]] void gif_cut_short(ByteSource& source, const std::string& name) {
    if (!source.error().empty())
        fail(ErrorKind::input, "cannot read {}: {}", name, source.error());
    truncated(name, gif, source.offset(), "no trailer");
}

void skip_bytes(ByteSource& source, const std::string& name, std::size_t n) {
    if (source.read(nullptr, n) != n)
        gif_cut_short(source, name);
}

int next_byte(ByteSource& source, const std::string& name) {
    const int byte = source.get();
    if (byte < 0)
        gif_cut_short(source, name);
    return byte;
}

/// Skips a chain of data sub-blocks up to its zero-length terminator.
void skip_sub_blocks(ByteSource& source, const std::string& name) {
    for (int n = next_byte(source, name); n != 0; n = next_byte(source, name))
        skip_bytes(source, name, static_cast<std::size_t>(n));
}

void skip_colour_table(ByteSource& source, const std::string& name, int flags) {
    if (flags & 0x80)
        skip_bytes(source, name, 3 * (std::size_t(2) << (flags & 7)));
}

/// Walks the blocks from the current position to the trailer: every frame's descriptor and
/// sub-block chain is read, none is decoded. A file cut short anywhere is refused, as for the
/// other formats, rather than decoded into a partly empty picture.
void skip_to_trailer(ByteSource& source, const std::string& name, bool have_frame) {
    for (;;) {
        const std::uint64_t at = source.offset();
        const int block = source.get();
        if (block < 0)
            gif_cut_short(source, name);
        if (block == 0x21) {  // extension: label, then sub-blocks
            skip_bytes(source, name, 1);
            skip_sub_blocks(source, name);
        } else if (block == 0x2C) {  // image descriptor, colour table, LZW code size, data
            std::uint8_t descriptor[9];
            if (source.read(descriptor, 9) != 9)
                gif_cut_short(source, name);
            skip_colour_table(source, name, descriptor[8]);
            skip_bytes(source, name, 1);
            skip_sub_blocks(source, name);
            have_frame = true;
        } else if (block == 0x3B) {
            if (!have_frame)
                corrupt(name, gif, "no image frame");
            return;
        } else {
            corrupt(name, gif, "unknown block 0x{:02x} at byte {}", block, at);
        }
    }
}

int gif_read(GifFileType* file, GifByteType* out, int size) {
    auto* source = static_cast<ByteSource*>(file->UserData);
    return size <= 0 ? 0 : static_cast<int>(source->read(out, static_cast<std::size_t>(size)));
}

struct GifCloser {
    void operator()(GifFileType* file) const noexcept {
        int error = 0;
        DGifCloseFile(file, &error);
    }
};
using GifHandle = std::unique_ptr<GifFileType, GifCloser>;

[[noreturn]] void gif_failed(ByteSource& source, const std::string& name, int error) {
    if (error == D_GIF_ERR_READ_FAILED || error == D_GIF_ERR_EOF_TOO_SOON)
        gif_cut_short(source, name);
    const char* text = GifErrorString(error);
    corrupt(name, gif, "{}", as_detail(text ? text : "the decoder failed"));
}

/// Transparent palette index of a Graphic Control Extension, or -1.
int transparent_index(const GifByteType* extension) {
    GraphicsControlBlock control{};
    if (extension && DGifExtensionToGCB(extension[0], extension + 1, &control) == GIF_OK)
        return control.TransparentColor;
    return -1;
}

/// Decodes the frame whose descriptor giflib has just read onto `screen` (white), clipped.
void decode_gif_frame(GifFileType* file, ByteSource& source, const std::string& name,
                      int transparent, Image& screen) {
    const GifImageDesc& frame = file->Image;
    const ColorMapObject* map = frame.ColorMap ? frame.ColorMap : file->SColorMap;
    if (!map)
        corrupt(name, gif, "no colour table for the first frame");
    if (frame.Width <= 0 || frame.Height <= 0)
        corrupt(name, gif, "the first frame is {} x {} pixels", frame.Width, frame.Height);
    std::vector<GifPixelType> line(static_cast<std::size_t>(frame.Width));
    // Interlaced frames come in four passes: every 8th row from 0, every 8th from 4, every 4th
    // from 2, every 2nd from 1.
    static constexpr int starts[4] = {0, 4, 2, 1}, steps[4] = {8, 8, 4, 2};
    const int passes = frame.Interlace ? 4 : 1;
    for (int pass = 0; pass < passes; ++pass) {
        const int start = frame.Interlace ? starts[pass] : 0;
        const int step = frame.Interlace ? steps[pass] : 1;
        for (int row = start; row < frame.Height; row += step) {
            if (DGifGetLine(file, line.data(), frame.Width) != GIF_OK)
                gif_failed(source, name, file->Error);
            const int y = frame.Top + row;
            if (y < 0 || y >= screen.height)
                continue;
            for (int x = 0; x < frame.Width; ++x) {
                const int sx = frame.Left + x;
                const int index = line[static_cast<std::size_t>(x)];
                if (sx >= screen.width || index == transparent)
                    continue;
                std::uint8_t* out = screen.at(sx, y);
                if (index < map->ColorCount) {
                    const GifColorType& c = map->Colors[index];
                    out[0] = c.Red;
                    out[1] = c.Green;
                    out[2] = c.Blue;
                } else {  // an index past the colour table: black, as the palette's zero fill
                    out[0] = out[1] = out[2] = 0;
                }
            }
        }
    }
}

}  // namespace

ImageInfo gif_info(ByteSource& source, const std::string& name) {
    ImageInfo info{gif};
    std::uint8_t header[13];
    if (source.read(header, 13) != 13)
        truncated(name, gif, source.offset(), "no complete header");
    info.width = header[6] | (header[7] << 8);
    info.height = header[8] | (header[9] << 8);
    if (info.width == 0 || info.height == 0)
        corrupt(name, gif, "header declares {} x {} pixels", info.width, info.height);
    skip_colour_table(source, name, header[10]);
    skip_to_trailer(source, name, false);
    return info;
}

DecodedImage decode_gif(ByteSource& source, const std::string& name, std::int64_t max_pixels) {
    int error = 0;
    const GifHandle file(DGifOpen(&source, gif_read, &error));
    if (!file)
        gif_failed(source, name, error);
    const int width = file->SWidth, height = file->SHeight;
    if (width <= 0 || height <= 0)
        corrupt(name, gif, "header declares {} x {} pixels", width, height);
    if (std::int64_t(width) * height > max_pixels)
        fail(ErrorKind::input,
             "{} declares {} x {} pixels, more than the limit of {:.1f} megapixels", name, width,
             height, double(max_pixels) / 1e6);
    DecodedImage decoded;
    int transparent = -1;
    for (;;) {
        GifRecordType record = UNDEFINED_RECORD_TYPE;
        if (DGifGetRecordType(file.get(), &record) != GIF_OK)
            gif_failed(source, name, file->Error);
        if (record == EXTENSION_RECORD_TYPE) {
            int code = 0;
            GifByteType* extension = nullptr;
            if (DGifGetExtension(file.get(), &code, &extension) != GIF_OK)
                gif_failed(source, name, file->Error);
            if (code == GRAPHICS_EXT_FUNC_CODE)
                transparent = transparent_index(extension);
            while (extension) {
                if (DGifGetExtensionNext(file.get(), &extension) != GIF_OK)
                    gif_failed(source, name, file->Error);
            }
        } else if (record == IMAGE_DESC_RECORD_TYPE) {
            if (DGifGetImageDesc(file.get()) != GIF_OK)
                gif_failed(source, name, file->Error);
            decoded.image = Image(width, height, 3, 255);
            decode_gif_frame(file.get(), source, name, transparent, decoded.image);
            break;
        } else {
            corrupt(name, gif, "no image frame");
        }
    }
    // The rest of the file is only walked, to its trailer: later frames are not decoded.
    skip_to_trailer(source, name, true);
    return decoded;
}

// ---- JPEG ------------------------------------------------------------------------------------

namespace {

constexpr ImageFormat jpeg = ImageFormat::jpeg;

/// Below this fraction of the picture decoded from real data, a JPEG whose data ends early is
/// refused rather than handed on with the rest filled in.
constexpr double jpeg_min_decoded = 0.9;

/// libjpeg's error manager plus what the callbacks record. Trivially destructible.
struct JpegErrors {
    jpeg_error_mgr manager;  ///< first: libjpeg hands callbacks a pointer to it
    std::jmp_buf jump;
    char message[JMSG_LENGTH_MAX];
    bool data_ended;          ///< the entropy-coded data ran out before the last row
    bool data_ended_refused;  ///< ... too early: the decode was stopped (message says why)
    unsigned data_end_row;    ///< iMCU rows complete when it did
    unsigned total_rows;      ///< iMCU rows of the picture
    int data_end_scan;        ///< the scan it happened in (1 = the first)
    bool multi_scan;
    int warning_codes[4];
    char warning_texts[4][JMSG_LENGTH_MAX];
    int warning_count;
};

void jpeg_on_error(j_common_ptr cinfo) {
    auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
    (*cinfo->err->format_message)(cinfo, errors->message);
    std::longjmp(errors->jump, 1);
}

void jpeg_on_output(j_common_ptr) {}  // never print

void jpeg_on_emit(j_common_ptr cinfo, int level) {
    if (level >= 0)
        return;  // trace messages
    auto* errors = reinterpret_cast<JpegErrors*>(cinfo->err);
    ++cinfo->err->num_warnings;
    const int code = cinfo->err->msg_code;
    if ((code == JWRN_HIT_MARKER || code == JWRN_JPEG_EOF) && cinfo->is_decompressor) {
        if (errors->data_ended)
            return;
        auto* d = reinterpret_cast<j_decompress_ptr>(cinfo);
        errors->data_ended = true;
        errors->data_end_row = d->input_iMCU_row;
        errors->total_rows = d->total_iMCU_rows;
        errors->data_end_scan = d->input_scan_number;
        errors->multi_scan = jpeg_has_multiple_scans(d);
        const bool first_scan = !errors->multi_scan || errors->data_end_scan <= 1;
        if (first_scan && errors->total_rows > 0 &&
            double(errors->data_end_row) < jpeg_min_decoded * double(errors->total_rows)) {
            // Stop now: decoding the rest would only fill a full-size picture with grey.
            errors->data_ended_refused = true;
            std::longjmp(errors->jump, 1);
        }
        return;
    }
    for (int i = 0; i < errors->warning_count; ++i) {
        if (errors->warning_codes[i] == code)
            return;
    }
    if (errors->warning_count < 4) {
        errors->warning_codes[errors->warning_count] = code;
        (*cinfo->err->format_message)(cinfo, errors->warning_texts[errors->warning_count]);
        ++errors->warning_count;
    }
}

/// Creates the decompressor and reads the header; false when libjpeg failed.
bool jpeg_header_guarded(jpeg_decompress_struct* cinfo, JpegErrors* errors,
                         const std::uint8_t* data, unsigned long size) {
    if (setjmp(errors->jump))
        return false;
    jpeg_create_decompress(cinfo);
    jpeg_mem_src(cinfo, data, size);
    jpeg_read_header(cinfo, TRUE);
    if (cinfo->num_components == 4)
        cinfo->out_color_space = JCS_CMYK;  // YCCK is converted to CMYK by libjpeg
    else if (cinfo->num_components == 1)
        cinfo->out_color_space = JCS_GRAYSCALE;
    else
        cinfo->out_color_space = JCS_RGB;
    jpeg_calc_output_dimensions(cinfo);
    return true;
}

/// One decoded row (grey, RGB or CMYK) to RGB. CMYK is in the Adobe convention (stored values
/// are 255 - ink): red = c * k / 255, as for green and blue.
void jpeg_row_to_rgb(const std::uint8_t* in, int components, std::uint8_t* out, unsigned width) {
    if (components == 1) {
        for (unsigned x = 0; x < width; ++x)
            out[3 * x] = out[3 * x + 1] = out[3 * x + 2] = in[x];
    } else {
        for (unsigned x = 0; x < width; ++x) {
            const int k = in[4 * x + 3];
            for (int c = 0; c < 3; ++c)
                out[3 * x + c] = static_cast<std::uint8_t>((in[4 * x + c] * k + 127) / 255);
        }
    }
}

/// Decodes every row into `pixels` (reserved for the whole picture; grown a row at a time, so
/// that a picture refused part-way has not touched the memory of the rest). `row` holds one
/// row of output_components samples. False when libjpeg failed.
bool jpeg_pixels_guarded(jpeg_decompress_struct* cinfo, JpegErrors* errors,
                         std::vector<std::uint8_t>* pixels, std::uint8_t* row) {
    if (setjmp(errors->jump))
        return false;
    jpeg_start_decompress(cinfo);
    const std::size_t stride = std::size_t(cinfo->output_width) * 3;
    while (cinfo->output_scanline < cinfo->output_height) {
        const std::size_t at = pixels->size();
        pixels->resize(at + stride);  // within the reserved capacity: never throws
        std::uint8_t* out = pixels->data() + at;
        JSAMPROW rows[1] = {cinfo->out_color_space == JCS_RGB ? out : row};
        if (jpeg_read_scanlines(cinfo, rows, 1) != 1)
            return false;
        if (cinfo->out_color_space != JCS_RGB)
            jpeg_row_to_rgb(row, cinfo->output_components, out, cinfo->output_width);
    }
    jpeg_finish_decompress(cinfo);
    return true;
}

}  // namespace

DecodedImage decode_jpeg(Bytes bytes, const std::string& name) {
    JpegErrors errors{};
    jpeg_decompress_struct cinfo{};
    cinfo.err = jpeg_std_error(&errors.manager);
    errors.manager.error_exit = jpeg_on_error;
    errors.manager.output_message = jpeg_on_output;
    errors.manager.emit_message = jpeg_on_emit;
    struct Destroy {
        jpeg_decompress_struct* cinfo;
        ~Destroy() { jpeg_destroy_decompress(cinfo); }
    } destroy{&cinfo};

    DecodedImage decoded;
    std::vector<std::uint8_t> row;
    bool ok = jpeg_header_guarded(&cinfo, &errors, bytes.data(), bytes.size());
    if (ok) {
        const std::size_t width = cinfo.output_width, height = cinfo.output_height;
        decoded.image.width = static_cast<int>(width);
        decoded.image.height = static_cast<int>(height);
        decoded.image.pixels.reserve(width * height * 3);
        row.resize(width * 4);
        ok = jpeg_pixels_guarded(&cinfo, &errors, &decoded.image.pixels, row.data());
    }
    // An iMCU row is max_v_samp_factor blocks of 8 rows.
    const std::uint64_t imcu_height = std::uint64_t(cinfo.max_v_samp_factor) * DCTSIZE;
    if (errors.data_ended_refused)
        fail(ErrorKind::input,
             "{} is a truncated or corrupt JPEG file: its image data ends after {} of the {} "
             "rows its header declares ({} x {} pixels)",
             name, std::min<std::uint64_t>(cinfo.image_height, errors.data_end_row * imcu_height),
             cinfo.image_height, cinfo.image_width, cinfo.image_height);
    if (!ok)
        corrupt(name, jpeg, "{}", as_detail(errors.message));
    if (errors.data_ended && errors.multi_scan && errors.data_end_scan > 1) {
        add_warning(decoded.warnings,
                    fmt::format("{}: the JPEG data ends before its last scans; the picture is "
                                "decoded at reduced detail",
                                name));
    } else if (errors.data_ended) {
        const std::uint64_t missing = std::min<std::uint64_t>(
            cinfo.output_height,
            std::uint64_t(errors.total_rows - errors.data_end_row) * imcu_height);
        add_warning(decoded.warnings,
                    fmt::format("{}: the JPEG data ends early; the last {} of its {} rows are "
                                "filled in",
                                name, missing, cinfo.output_height));
    }
    for (int i = 0; i < errors.warning_count; ++i)
        add_warning(decoded.warnings, fmt::format("{}: damaged JPEG data, decoded anyway ({})",
                                                  name, as_detail(errors.warning_texts[i])));
    return decoded;
}

// ---- PNG -------------------------------------------------------------------------------------

namespace {

constexpr ImageFormat png = ImageFormat::png;

/// The reader's input and what libpng's callbacks record. Trivially destructible.
struct PngState {
    ByteSource* source;
    char message[256];
    char warnings[4][256];
    int warning_count;
};

void png_on_error(png_structp reader, png_const_charp message) {
    auto* state = static_cast<PngState*>(png_get_error_ptr(reader));
    std::snprintf(state->message, sizeof state->message, "%s", message);
    png_longjmp(reader, 1);
}

void png_on_warning(png_structp reader, png_const_charp message) {
    auto* state = static_cast<PngState*>(png_get_error_ptr(reader));
    for (int i = 0; i < state->warning_count; ++i) {
        if (std::strcmp(state->warnings[i], message) == 0)
            return;
    }
    if (state->warning_count < 4)
        std::snprintf(state->warnings[state->warning_count++], 256, "%s", message);
}

void png_on_read(png_structp reader, png_bytep out, std::size_t size) {
    auto* state = static_cast<PngState*>(png_get_io_ptr(reader));
    if (state->source->read(out, size) != size)
        png_error(reader, "the file ends inside a chunk");
}

/// Reads the header and sets the transformations to 8-bit RGB or RGBA; false when libpng failed.
bool png_header_guarded(png_structp reader, png_infop info, PngState* state, int* passes) {
    if (setjmp(png_jmpbuf(reader)))
        return false;
    png_set_read_fn(reader, state, png_on_read);
    // Colour management, text, time and the like are not used: skipped, never parsed (and never
    // a warning about a profile). IHDR, PLTE, tRNS, IDAT and IEND are still read.
    png_set_keep_unknown_chunks(reader, PNG_HANDLE_CHUNK_NEVER, nullptr, -1);
    png_read_info(reader, info);
    png_set_scale_16(reader);  // 16 -> 8 bits in the decoder: v * 255 / 65535, rounded
    png_set_expand(reader);    // palette -> RGB, grey < 8 bits -> 8, tRNS -> alpha
    png_set_gray_to_rgb(reader);
    *passes = png_set_interlace_handling(reader);
    png_read_update_info(reader, info);
    return true;
}

/// Composites one RGBA row over white into RGB.
void rgba_row_over_white(const std::uint8_t* rgba, std::uint8_t* rgb, std::size_t width) {
    for (std::size_t x = 0; x < width; ++x)
        for (int c = 0; c < 3; ++c)
            rgb[3 * x + c] = over_white(rgba[4 * x + c], rgba[4 * x + 3]);
}

/// Reads a non-interlaced picture row by row into `pixels` (reserved; grown a row at a time),
/// through `row` (one RGBA row) when it has alpha. False when libpng failed.
bool png_rows_guarded(png_structp reader, png_infop info, std::vector<std::uint8_t>* pixels,
                      std::uint8_t* row, std::size_t width, std::size_t height, bool alpha) {
    if (setjmp(png_jmpbuf(reader)))
        return false;
    for (std::size_t y = 0; y < height; ++y) {
        const std::size_t at = pixels->size();
        pixels->resize(at + width * 3);  // within the reserved capacity: never throws
        std::uint8_t* out = pixels->data() + at;
        png_read_row(reader, alpha ? row : out, nullptr);
        if (alpha)
            rgba_row_over_white(row, out, width);
    }
    png_read_end(reader, info);
    return true;
}

/// Reads an interlaced picture (all passes) through `rows` (one pointer per row); false when
/// libpng failed.
bool png_image_guarded(png_structp reader, png_infop info, png_bytepp rows) {
    if (setjmp(png_jmpbuf(reader)))
        return false;
    png_read_image(reader, rows);
    png_read_end(reader, info);
    return true;
}

}  // namespace

DecodedImage decode_png(ByteSource& source, const std::string& name) {
    PngState state{};
    state.source = &source;
    png_structp reader =
        png_create_read_struct(PNG_LIBPNG_VER_STRING, &state, png_on_error, png_on_warning);
    png_infop info = reader ? png_create_info_struct(reader) : nullptr;
    struct Destroy {
        png_structp* reader;
        png_infop* info;
        ~Destroy() { png_destroy_read_struct(reader, info, nullptr); }
    } destroy{&reader, &info};
    if (!info)
        fail(ErrorKind::internal, "{}: libpng could not start (out of memory?)", name);

    DecodedImage decoded;
    Image& image = decoded.image;
    int passes = 1;
    bool ok = png_header_guarded(reader, info, &state, &passes);
    if (ok) {
        const std::size_t width = png_get_image_width(reader, info);
        const std::size_t height = png_get_image_height(reader, info);
        const bool alpha = png_get_channels(reader, info) == 4;
        image.width = static_cast<int>(width);
        image.height = static_cast<int>(height);
        if (passes == 1) {
            image.pixels.reserve(width * height * 3);
            std::vector<std::uint8_t> row(alpha ? width * 4 : 0);
            ok = png_rows_guarded(reader, info, &image.pixels, row.data(), width, height, alpha);
        } else {
            // Every pass touches the whole picture: decode into full size (RGBA when there is
            // alpha), then composite.
            std::vector<std::uint8_t> rgba(alpha ? width * height * 4 : 0);
            image.pixels.resize(width * height * 3);
            std::vector<png_bytep> rows(height);
            for (std::size_t y = 0; y < height; ++y)
                rows[y] = alpha ? rgba.data() + y * width * 4 : image.pixels.data() + y * width * 3;
            ok = png_image_guarded(reader, info, rows.data());
            for (std::size_t y = 0; ok && alpha && y < height; ++y)
                rgba_row_over_white(rows[y], image.pixels.data() + y * width * 3, width);
        }
    }
    if (!ok && !source.error().empty())
        fail(ErrorKind::input, "cannot read {}: {}", name, source.error());
    if (!ok)
        corrupt(name, png, "{}", as_detail(state.message));
    for (int i = 0; i < state.warning_count; ++i)
        add_warning(decoded.warnings, fmt::format("{}: damaged PNG data, decoded anyway ({})", name,
                                                  as_detail(state.warnings[i])));
    return decoded;
}

// ---- WebP ------------------------------------------------------------------------------------

namespace {

const char* webp_status_text(VP8StatusCode status) {
    switch (status) {
        case VP8_STATUS_OUT_OF_MEMORY:
            return "out of memory";
        case VP8_STATUS_INVALID_PARAM:
            return "invalid parameters";
        case VP8_STATUS_BITSTREAM_ERROR:
            return "corrupt bitstream";
        case VP8_STATUS_UNSUPPORTED_FEATURE:
            return "a feature the decoder does not support";
        case VP8_STATUS_NOT_ENOUGH_DATA:
            return "the data ends early";
        default:
            return "the decoder failed";
    }
}

}  // namespace

DecodedImage decode_webp(Bytes bytes, const std::string& name) {
    constexpr ImageFormat webp = ImageFormat::webp;
    WebPDecoderConfig config;
    if (!WebPInitDecoderConfig(&config))
        fail(ErrorKind::internal, "{}: libwebp version mismatch", name);
    VP8StatusCode status = WebPGetFeatures(bytes.data(), bytes.size(), &config.input);
    if (status == VP8_STATUS_NOT_ENOUGH_DATA)
        truncated(name, webp, bytes.size(), "the bitstream ends early");
    if (status != VP8_STATUS_OK)
        corrupt(name, webp, "{}", webp_status_text(status));
    if (config.input.has_animation)
        corrupt(name, webp, "an animated WebP (save one frame as a still image)");
    const int width = config.input.width, height = config.input.height;
    const bool alpha = config.input.has_alpha;
    DecodedImage decoded;
    decoded.image = Image(width, height, 3);
    std::vector<std::uint8_t> rgba(alpha ? std::size_t(width) * height * 4 : 0);
    config.output.colorspace = alpha ? MODE_RGBA : MODE_RGB;
    config.output.is_external_memory = 1;
    config.output.u.RGBA.rgba = alpha ? rgba.data() : decoded.image.pixels.data();
    config.output.u.RGBA.stride = width * (alpha ? 4 : 3);
    config.output.u.RGBA.size = alpha ? rgba.size() : decoded.image.pixels.size();
    status = WebPDecode(bytes.data(), bytes.size(), &config);
    WebPFreeDecBuffer(&config.output);
    if (status == VP8_STATUS_NOT_ENOUGH_DATA)
        truncated(name, webp, bytes.size(), "the bitstream ends early");
    if (status != VP8_STATUS_OK)
        corrupt(name, webp, "{}", webp_status_text(status));
    if (alpha)
        rgba_row_over_white(rgba.data(), decoded.image.pixels.data(), std::size_t(width) * height);
    return decoded;
}

// ---- TIFF ------------------------------------------------------------------------------------

namespace {

constexpr ImageFormat tiff = ImageFormat::tiff;

/// The reader's input and what libtiff's handlers record.
struct TiffState {
    Bytes bytes;
    std::uint64_t position = 0;
    std::string error;  ///< the first error libtiff reported
    std::vector<std::string> warnings;
};

std::string tiff_format(const char* module, const char* format, va_list args) {
    char text[512];
    std::vsnprintf(text, sizeof text, format, args);
    return module && *module ? fmt::format("{}: {}", module, text) : std::string(text);
}

int tiff_on_error(TIFF*, void* user, const char* module, const char* format, va_list args) {
    auto* state = static_cast<TiffState*>(user);
    if (state->error.empty())
        state->error = tiff_format(module, format, args);
    return 1;  // handled: libtiff's global handlers (stderr) are not called
}

int tiff_on_warning(TIFF*, void* user, const char* module, const char* format, va_list args) {
    auto* state = static_cast<TiffState*>(user);
    const std::string text = tiff_format(module, format, args);
    // Tags libtiff does not know say nothing about the pixels: not worth a warning.
    if (text.find("nknown field") == std::string::npos)
        add_warning(state->warnings, text);
    return 1;
}

tmsize_t tiff_read(thandle_t handle, void* out, tmsize_t size) {
    auto* state = static_cast<TiffState*>(handle);
    if (size < 0 || state->position >= state->bytes.size())
        return 0;
    const auto n =
        std::min<std::uint64_t>(std::uint64_t(size), state->bytes.size() - state->position);
    std::memcpy(out, state->bytes.data() + state->position, n);
    state->position += n;
    return static_cast<tmsize_t>(n);
}

tmsize_t tiff_write(thandle_t, void*, tmsize_t) {
    return -1;
}

toff_t tiff_seek(thandle_t handle, toff_t offset, int whence) {
    auto* state = static_cast<TiffState*>(handle);
    const std::uint64_t base = whence == SEEK_CUR   ? state->position
                               : whence == SEEK_END ? state->bytes.size()
                                                    : 0;
    state->position = base + offset;
    return state->position;
}

int tiff_close(thandle_t) {
    return 0;
}

toff_t tiff_size(thandle_t handle) {
    return static_cast<TiffState*>(handle)->bytes.size();
}

int tiff_map(thandle_t, void**, toff_t*) {
    return 0;
}

void tiff_unmap(thandle_t, void*, toff_t) {}

/// Rows of `raster` (ABGR words, premultiplied alpha, as libtiff's RGBA interface gives them)
/// over white into RGB.
void tiff_rows_to_rgb(const std::uint32_t* raster, std::size_t count, std::uint8_t* rgb) {
    for (std::size_t i = 0; i < count; ++i) {
        const std::uint32_t p = raster[i];
        const int a = static_cast<int>(TIFFGetA(p));
        rgb[3 * i] = static_cast<std::uint8_t>(std::min(255, int(TIFFGetR(p)) + 255 - a));
        rgb[3 * i + 1] = static_cast<std::uint8_t>(std::min(255, int(TIFFGetG(p)) + 255 - a));
        rgb[3 * i + 2] = static_cast<std::uint8_t>(std::min(255, int(TIFFGetB(p)) + 255 - a));
    }
}

}  // namespace

DecodedImage decode_tiff(Bytes bytes, const std::string& name, std::int64_t max_pixels) {
    TiffState state;
    state.bytes = bytes;
    const auto failed = [&](const char* what) -> std::string {
        return as_detail(state.error.empty() ? what : state.error);
    };
    std::unique_ptr<TIFFOpenOptions, void (*)(TIFFOpenOptions*)> options(TIFFOpenOptionsAlloc(),
                                                                         TIFFOpenOptionsFree);
    if (!options)
        fail(ErrorKind::internal, "{}: libtiff could not start (out of memory?)", name);
    TIFFOpenOptionsSetErrorHandlerExtR(options.get(), tiff_on_error, &state);
    TIFFOpenOptionsSetWarningHandlerExtR(options.get(), tiff_on_warning, &state);
    std::unique_ptr<TIFF, void (*)(TIFF*)> file(
        TIFFClientOpenExt(name.c_str(), "rm", &state, tiff_read, tiff_write, tiff_seek, tiff_close,
                          tiff_size, tiff_map, tiff_unmap, options.get()),
        TIFFClose);
    if (!file)
        corrupt(name, tiff, "{}", failed("libtiff cannot open it"));
    char message[1024] = {};
    if (!TIFFRGBAImageOK(file.get(), message))
        corrupt(name, tiff, "{}", as_detail(message));
    TIFFRGBAImage reader{};
    if (!TIFFRGBAImageBegin(&reader, file.get(), 0, message))
        corrupt(name, tiff, "{}", as_detail(message));
    struct End {
        TIFFRGBAImage* reader;
        ~End() { TIFFRGBAImageEnd(reader); }
    } end{&reader};
    reader.req_orientation = reader.orientation;  // as stored: decode_image applies orientation

    const std::uint32_t width = reader.width, height = reader.height;
    // The image libtiff decodes may be another than the one the header check read: its size is
    // checked again before anything is allocated.
    if (width == 0 || height == 0 || std::int64_t(width) * std::int64_t(height) > max_pixels)
        fail(ErrorKind::input, "{}: the TIFF image is {} x {} pixels, more than the {} allowed",
             name, width, height, max_pixels);
    std::uint32_t band = 0;
    if (TIFFIsTiled(file.get()))
        TIFFGetField(file.get(), TIFFTAG_TILELENGTH, &band);
    else
        TIFFGetFieldDefaulted(file.get(), TIFFTAG_ROWSPERSTRIP, &band);
    band = std::clamp<std::uint32_t>(band, 1, height);
    DecodedImage decoded;
    decoded.image = Image(static_cast<int>(width), static_cast<int>(height), 3);
    std::vector<std::uint32_t> raster(std::size_t(width) * band);
    for (std::uint32_t y = 0; y < height; y += band) {
        const std::uint32_t rows = std::min(band, height - y);
        reader.row_offset = static_cast<int>(y);
        reader.col_offset = 0;
        if (!TIFFRGBAImageGet(&reader, raster.data(), width, rows))
            corrupt(name, tiff, "{}", failed("the decoder failed"));
        tiff_rows_to_rgb(raster.data(), std::size_t(width) * rows,
                         decoded.image.pixels.data() + std::size_t(y) * width * 3);
    }
    if (!state.error.empty())
        corrupt(name, tiff, "{}", as_detail(state.error));
    for (const std::string& warning : state.warnings)
        add_warning(decoded.warnings, fmt::format("{}: damaged TIFF data, decoded anyway ({})",
                                                  name, as_detail(warning)));
    return decoded;
}

}  // namespace facetween::io::detail
