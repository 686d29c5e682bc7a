facetween_add_test(render_test
  SOURCES framing_test.cpp renderer_test.cpp
  LIBS facetween::render facetween::animate facetween::io)
