# The interactive viewer (facetween view): GLFW window, Dear ImGui controls (Debian's
# libimgui-dev, with its GLFW and OpenGL 3 backends in libimgui.a), the render module's drawer.
find_package(glfw3 REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL)
pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)

add_library(facetween_viewer STATIC viewer.cpp)
target_include_directories(facetween_viewer PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}/include>)
target_include_directories(facetween_viewer PRIVATE /usr/include/imgui/backends)
target_link_libraries(facetween_viewer
    PUBLIC facetween::pipeline facetween::animate facetween::render
    PRIVATE facetween::morph facetween::io facetween::cv_private glfw OpenGL::OpenGL PkgConfig::IMGUI
            ${CMAKE_DL_LIBS})
facetween_warnings(facetween_viewer)
