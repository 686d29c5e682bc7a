// Uses the installed library: decodes a tiny generated image and prints the version.
#include <cstdio>

#include "facetween/core/version.hpp"
#include "facetween/io/image_io.hpp"

int main() {
    facetween::Image image(4, 3, 3, 200);
    const auto png = facetween::io::encode_image(image, "png");
    const facetween::Image back = facetween::io::decode_image(png, "generated.png");
    std::printf("facetween %s: decoded %d x %d\n", facetween::version_string, back.width,
                back.height);
    return back.width == 4 && back.height == 3 ? 0 : 1;
}
