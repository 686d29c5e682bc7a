// libFuzzer target: the model file parsers (eos MorphableModel and blendshapes cereal archives)
// on arbitrary bytes. The first byte picks the parser. Every input must parse or throw
// Error(model); anything else (a crash, a sanitizer report, another exception) is a finding.

#include <cstdint>
#include <cstdlib>
#include <span>

#include "facetween/core/error.hpp"
#include "facetween/model/morphable_model.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    using namespace facetween;
    if (size == 0)
        return 0;
    const std::span<const std::uint8_t> bytes(data + 1, size - 1);
    try {
        if (data[0] & 1) {
            const model::Blendshapes shapes = model::parse_blendshapes(bytes, "fuzz-input");
            if (shapes.names.size() != static_cast<std::size_t>(shapes.deformations.cols()))
                std::abort();
        } else {
            model::parse_morphable_model(bytes, "fuzz-input");
        }
    } catch (const Error& e) {
        if (e.kind() != ErrorKind::model)
            std::abort();
    }
    return 0;
}
