// libFuzzer target: the image loader (container checks + decoders) on arbitrary bytes.
// Every input must either decode into a consistent RGB image or throw Error(input); anything
// else (a crash, a sanitizer report, another exception) is a finding.

#include <cstdint>
#include <cstdlib>
#include <span>

#include "facetween/core/error.hpp"
#include "facetween/io/image_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace facetween;
    const std::span<const std::uint8_t> bytes(data, size);
    io::LoadImageOptions options;
    options.max_pixels = 4'000'000;  // bounds the memory of one input (the default is 100 M)
    try {
        const Image image = io::decode_image(bytes, "fuzz-input", options);
        if (image.empty() || image.channels != 3 ||
            image.pixels.size() != std::size_t(image.width) * image.height * 3)
            std::abort();
    } catch (const Error& e) {
        if (e.kind() != ErrorKind::input)
            std::abort();
    }
    return 0;
}
