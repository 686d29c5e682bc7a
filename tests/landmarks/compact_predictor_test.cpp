// The compact predictor's parser on payloads built by hand: a consistent one is used, and every
// inconsistency a payload with a valid hash could still hold (counts that overrun it, leaves
// that are not the splits' + 1, a split or an anchor that reads past its table, trailing bytes)
// is refused instead of read out of bounds.

#include <cstdint>
#include <cstring>
#include <memory>
#include <vector>

#include <dlib/image_processing.h>
#include <gtest/gtest.h>

#include "compact_predictor.hpp"

namespace facetween::landmarks::detail {
namespace {

struct Payload {
    std::vector<std::uint8_t> bytes;
    Payload& u32(std::uint32_t v) { return put(&v, 4); }
    Payload& f32(float v) { return put(&v, 4); }
    Payload& put(const void* p, std::size_t n) {
        const std::size_t at = bytes.size();
        bytes.resize(at + n);
        if (n > 0)
            std::memcpy(bytes.data() + at, p, n);
        return *this;
    }
};

/// Two parts, one level of one tree: a split of features (idx1, idx2) at threshold 0, two
/// leaves (+1 / -1 on every coordinate), `anchors` anchors on `anchor_part` with zero deltas.
Payload tiny(std::uint32_t idx1 = 0, std::uint32_t idx2 = 1, std::uint32_t leaves = 2,
             std::uint32_t anchors = 2, std::uint32_t anchor_part = 1) {
    Payload p;
    p.u32(4).f32(0.25f).f32(0.25f).f32(0.75f).f32(0.75f);  // initial shape: 2 parts
    p.u32(1);                                              // levels
    p.u32(1);                                              // trees
    p.u32(1).u32(idx1).u32(idx2).f32(0.0f);                // one split
    p.u32(leaves);
    for (std::uint32_t l = 0; l < leaves; ++l)
        for (int k = 0; k < 4; ++k)
            p.f32(l == 0 ? 1.0f : -1.0f);
    p.u32(anchors);
    for (std::uint32_t a = 0; a < anchors; ++a)
        p.u32(anchor_part);
    for (std::uint32_t a = 0; a < anchors; ++a)
        p.f32(0.0f).f32(0.0f);
    return p;
}

std::unique_ptr<CompactPredictor> parse(const Payload& p) {
    auto storage = std::make_shared<std::vector<std::uint8_t>>(p.bytes);
    return CompactPredictor::parse(storage, *storage);
}

TEST(CompactPredictor, AConsistentPayloadPlacesItsPoints) {
    const auto predictor = parse(tiny());
    ASSERT_TRUE(predictor);
    EXPECT_EQ(predictor->num_parts(), 2u);
    // Both anchors sample the same pixel, so the split's difference is 0 (not > 0): the right
    // child, the second leaf (-1 on every normalised coordinate).
    dlib::array2d<unsigned char> image(40, 40);
    dlib::assign_all_pixels(image, 100);
    const dlib::full_object_detection shape = (*predictor)(image, dlib::rectangle(0, 0, 39, 39));
    ASSERT_EQ(shape.num_parts(), 2u);
    const dlib::point_transform_affine to_image =
        dlib::impl::unnormalizing_tform(dlib::rectangle(0, 0, 39, 39));
    // (Points are whole pixels, as dlib rounds them.)
    EXPECT_EQ(shape.part(0), dlib::point(to_image(dlib::vector<float, 2>(-0.75f, -0.75f))));
    EXPECT_EQ(shape.part(1), dlib::point(to_image(dlib::vector<float, 2>(-0.25f, -0.25f))));
}

TEST(CompactPredictor, AnInconsistentPayloadIsRefused) {
    EXPECT_FALSE(parse(Payload{}));
    Payload odd;
    odd.u32(3).f32(0).f32(0).f32(0).u32(0);
    EXPECT_FALSE(parse(odd));
    EXPECT_FALSE(parse(tiny(0, 2)));           // a split reads a feature past the anchors
    EXPECT_FALSE(parse(tiny(0, 1, 3)));        // three leaves for one split
    EXPECT_FALSE(parse(tiny(0, 1, 2, 2, 2)));  // an anchor on a part that does not exist
    Payload trailing = tiny();
    trailing.u32(0);
    EXPECT_FALSE(parse(trailing));
    // Cut anywhere, the payload is refused.
    const Payload whole = tiny();
    for (std::size_t n = 0; n < whole.bytes.size(); ++n) {
        Payload cut;
        cut.put(whole.bytes.data(), n);
        EXPECT_FALSE(parse(cut)) << n << " bytes";
    }
    // A count far beyond the payload.
    Payload huge;
    huge.u32(4).f32(0).f32(0).f32(0).f32(0).u32(0xFFFFFFFFu);
    EXPECT_FALSE(parse(huge));
}

}  // namespace
}  // namespace facetween::landmarks::detail
