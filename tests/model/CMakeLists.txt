facetween_add_test(facetween_model_test SOURCES model_test.cpp LIBS facetween::model)
facetween_add_test(facetween_mouth_test SOURCES mouth_test.cpp LIBS facetween::model)
facetween_add_test(facetween_subdivide_test SOURCES subdivide_test.cpp LIBS facetween::model)
