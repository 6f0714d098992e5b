# atrs_envgen: maps, A* front end, convex corridors, ProblemGenerator.
find_package(OpenMP REQUIRED)
find_library(LIBNOISE_LIBRARY NAMES noise REQUIRED)
find_path(LIBNOISE_INCLUDE_DIR libnoise/noise.h REQUIRED)

add_library(atrs_envgen
  src/voxel_map.cpp
  src/maps.cpp
  src/astar.cpp
  src/corridor.cpp
  src/front_end.cpp
  src/generator.cpp
  src/point_cloud.cpp)
add_library(atrs::envgen ALIAS atrs_envgen)
target_include_directories(atrs_envgen PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_include_directories(atrs_envgen PRIVATE ${LIBNOISE_INCLUDE_DIR})
target_link_libraries(atrs_envgen PUBLIC atrs_solver PRIVATE ${LIBNOISE_LIBRARY} OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json)
