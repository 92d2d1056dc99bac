# A program that uses sculptor as a library: find_package(sculptor) after
# `cmake --install build/release --prefix PREFIX`, then -DCMAKE_PREFIX_PATH=PREFIX (README,
# "From C++"). tests/readme_examples.sh builds and runs it.
cmake_minimum_required(VERSION 3.22)
project(sculptor_example LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
find_package(sculptor REQUIRED)
add_executable(head_example main.cpp)
target_link_libraries(head_example PRIVATE sculptor::sculptor)
