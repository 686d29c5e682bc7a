#pragma once
// The pipeline tests' Resources (detector and model), loaded once per test binary.

#include "facetween/pipeline/resources.hpp"
#include "test_support.hpp"

namespace facetween::test {

inline pipeline::Resources& pipeline_resources() {
    static pipeline::Resources instance(model_dir());
    return instance;
}

}  // namespace facetween::test
