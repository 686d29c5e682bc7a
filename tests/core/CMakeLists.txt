facetween_add_test(core_test SOURCES normals_test.cpp LIBS facetween::core)
