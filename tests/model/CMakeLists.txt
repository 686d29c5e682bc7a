facetween_add_test(facetween_model_test SOURCES model_test.cpp LIBS facetween::model)
facetween_add_test(facetween_mouth_test SOURCES mouth_test.cpp LIBS facetween::model)
facetween_add_test(facetween_subdivide_test SOURCES subdivide_test.cpp LIBS facetween::model)
# SHA256SUMS of the model folder and the plausibility checks of the model's values.
facetween_add_test(facetween_checksum_test SOURCES checksum_test.cpp LIBS facetween::model)
