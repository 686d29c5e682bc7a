facetween_add_module(model
  SOURCES morphable_model.cpp face_model.cpp mouth.cpp subdivide.cpp
  PUBLIC facetween::core
  PRIVATE facetween::io toml11::toml11 nlohmann_json::nlohmann_json)
target_compile_definitions(facetween_model PRIVATE
    FACETWEEN_INSTALL_MODEL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/facetween/sfm")
