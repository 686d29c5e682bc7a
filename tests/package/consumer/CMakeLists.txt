# A program outside the project that uses the installed facetween package.
cmake_minimum_required(VERSION 3.25)
project(facetween_consumer LANGUAGES CXX)
find_package(facetween REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE facetween::facetween)
