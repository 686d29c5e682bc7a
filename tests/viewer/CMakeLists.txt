facetween_add_test(scene_test SOURCES scene_test.cpp LIBS facetween::pipeline)
if(TARGET facetween_viewer)
  facetween_add_test(viewer_test SOURCES viewer_test.cpp
    LIBS facetween::pipeline facetween::render facetween::morph facetween::animate facetween::io)
endif()
