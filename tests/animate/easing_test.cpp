#include "facetween/animate/easing.hpp"

#include <gtest/gtest.h>

#include "facetween/core/error.hpp"

namespace facetween::animate {
namespace {

constexpr Easing all_easings[] = {Easing::linear, Easing::smoothstep, Easing::ease_in_out};

TEST(Easing, ParsesTheCommandLineNames) {
    EXPECT_EQ(parse_easing("linear"), Easing::linear);
    EXPECT_EQ(parse_easing("smoothstep"), Easing::smoothstep);
    EXPECT_EQ(parse_easing("ease-in-out"), Easing::ease_in_out);
    for (const Easing e : all_easings)
        EXPECT_EQ(parse_easing(easing_name(e)), e);
}

TEST(Easing, RefusesUnknownNamesAsUsageErrors) {
    for (const char* name : {"", "Linear", "ease_in_out", "cubic", "linear "}) {
        try {
            parse_easing(name);
            ADD_FAILURE() << "accepted '" << name << "'";
        } catch (const Error& e) {
            EXPECT_EQ(e.kind(), ErrorKind::usage);
            EXPECT_NE(std::string(e.what()).find("ease-in-out"), std::string::npos) << e.what();
        }
    }
}

TEST(Easing, EndpointsAreExactAndCurvesMonotonic) {
    for (const Easing e : all_easings) {
        EXPECT_EQ(ease(e, 0.0f), 0.0f);
        EXPECT_EQ(ease(e, 1.0f), 1.0f);
        EXPECT_EQ(ease(e, -0.5f), 0.0f);
        EXPECT_EQ(ease(e, 2.0f), 1.0f);
        EXPECT_EQ(ease(e, std::numeric_limits<float>::quiet_NaN()), 0.0f);
        EXPECT_NEAR(ease(e, 0.5f), 0.5f, 1e-6f) << easing_name(e);  // all three are symmetric
        float previous = 0.0f;
        for (int i = 1; i <= 1000; ++i) {
            const float value = ease(e, i / 1000.0f);
            EXPECT_GE(value, previous) << easing_name(e) << " at " << i;
            previous = value;
        }
    }
}

TEST(Easing, SmoothCurvesStartSlowerThanLinear) {
    EXPECT_FLOAT_EQ(ease(Easing::linear, 0.1f), 0.1f);
    EXPECT_NEAR(ease(Easing::smoothstep, 0.1f), 0.028f, 1e-6f);
    EXPECT_NEAR(ease(Easing::ease_in_out, 0.1f), 0.004f, 1e-6f);
    EXPECT_NEAR(ease(Easing::ease_in_out, 0.9f), 0.996f, 1e-6f);
}

TEST(FrameTimes, PaperSequenceIsTenthsFromZeroToOne) {
    const std::vector<float> times = frame_times(11, Easing::linear, false);
    ASSERT_EQ(times.size(), 11u);
    EXPECT_EQ(times.front(), 0.0f);
    EXPECT_EQ(times.back(), 1.0f);
    for (int i = 0; i < 11; ++i)
        EXPECT_NEAR(times[i], i / 10.0f, 1e-7f);
}

TEST(FrameTimes, PingPongGoesBackWithoutRepeatingTheEnds) {
    const std::vector<float> times = frame_times(5, Easing::smoothstep, true);
    ASSERT_EQ(times.size(), 8u);
    EXPECT_EQ(times[0], 0.0f);
    EXPECT_EQ(times[4], 1.0f);
    for (int i = 1; i <= 3; ++i)
        EXPECT_EQ(times[4 + i], times[4 - i]);
    EXPECT_GT(times.back(), 0.0f);
    EXPECT_EQ(frame_times(2, Easing::linear, true), (std::vector<float>{0.0f, 1.0f}));
}

TEST(FrameTimes, RefusesTooFewFrames) {
    for (const int count : {-3, 0, 1, 100001}) {
        EXPECT_THROW(frame_times(count, Easing::linear, false), Error) << count;
    }
}

}  // namespace
}  // namespace facetween::animate
