# atrs_solver: the CADMM trajectory optimizer. Depends on Eigen and oneTBB only.
add_library(atrs_solver
  src/polynomial.cpp
  src/problem.cpp
  src/trajectory.cpp
  src/feasibility.cpp
  src/cadmm.cpp
  src/cadmm_split.cpp
  src/cadmm_stopping.cpp
  src/cadmm_metrics.cpp
  src/cadmm_dual.cpp
  src/knot_qp.cpp)
add_library(atrs::solver ALIAS atrs_solver)
target_include_directories(atrs_solver PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(atrs_solver PUBLIC Eigen3::Eigen PRIVATE TBB::tbb)

# atrs_solver_io: JSON reading/writing of problems, trajectories and settings.
add_library(atrs_solver_io src/json_io.cpp)
add_library(atrs::solver_io ALIAS atrs_solver_io)
target_link_libraries(atrs_solver_io PUBLIC atrs_solver PRIVATE nlohmann_json::nlohmann_json)
