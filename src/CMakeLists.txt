# Pipeline modules in layer order: each may depend only on those listed before it.
set_property(GLOBAL PROPERTY FACETWEEN_MODULES "")
set(_facetween_layers core io landmarks model fit texture morph animate render export pipeline)
foreach(module IN LISTS _facetween_layers)
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${module}/CMakeLists.txt")
    add_subdirectory(${module})
  endif()
endforeach()

# The umbrella target other programs link: facetween::facetween.
add_library(facetween INTERFACE)
add_library(facetween::facetween ALIAS facetween)
get_property(_facetween_modules GLOBAL PROPERTY FACETWEEN_MODULES)
target_link_libraries(facetween INTERFACE ${_facetween_modules})
install(TARGETS facetween EXPORT facetweenTargets)
