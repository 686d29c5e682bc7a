facetween_add_test(render_test
  SOURCES framing_test.cpp renderer_test.cpp mean_face_test.cpp
  LIBS facetween::render facetween::model facetween::io)
