# Out-of-tree consumer of an installed ATRS: cmake -S examples/minimal -B build-example
#   -DCMAKE_PREFIX_PATH=<install prefix>
cmake_minimum_required(VERSION 3.16)
project(atrs_minimal LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(atrs 0.1 REQUIRED)
add_executable(atrs_minimal main.cpp)
target_link_libraries(atrs_minimal PRIVATE atrs::planner)
