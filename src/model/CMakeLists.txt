# SHA-256 of the model files (checksums.cpp): OpenSSL's libcrypto (Debian package libssl-dev).
find_package(OpenSSL 3 REQUIRED COMPONENTS Crypto)
facetween_add_module(model
  SOURCES morphable_model.cpp face_model.cpp checksums.cpp mouth.cpp subdivide.cpp face_parts.cpp
  PUBLIC facetween::core
  PRIVATE facetween::io toml11::toml11 nlohmann_json::nlohmann_json OpenSSL::Crypto)
target_compile_definitions(facetween_model PRIVATE
    FACETWEEN_INSTALL_MODEL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/facetween/sfm")
