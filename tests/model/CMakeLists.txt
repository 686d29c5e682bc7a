facetween_add_test(facetween_model_test SOURCES model_test.cpp LIBS facetween::model)
