# atrs_planner (exported as atrs::planner): the deployment library. A shared library whose public
# headers (atrs/planner.hpp and the solver / envgen headers it includes) need Eigen only; the
# static atrs_solver, atrs_envgen, atrs_rl_env and atrs_rl (LibTorch) are linked into it
# privately, so a consumer's find_package(atrs) needs neither Torch nor TBB nor nlohmann.
#
# The sources compile once, as an object library, shared by the library and the `atrs` tool
# (which links the static libraries itself and must not load a second copy of them).
add_library(atrs_planner_objects OBJECT src/planner.cpp src/replanner.cpp src/replan_simulation.cpp
                                        src/replan_scenario.cpp)
target_include_directories(atrs_planner_objects PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(atrs_planner_objects PUBLIC atrs_solver atrs_solver_io atrs_envgen atrs_rl_env)
if(TARGET atrs_rl)
  target_link_libraries(atrs_planner_objects PUBLIC atrs_rl)
  target_compile_definitions(atrs_planner_objects PRIVATE ATRS_PLANNER_WITH_TORCH)
endif()

add_library(atrs_planner SHARED $<TARGET_OBJECTS:atrs_planner_objects>)
add_library(atrs::planner ALIAS atrs_planner)
target_include_directories(atrs_planner PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/solver/include>
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/envgen/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(atrs_planner PUBLIC Eigen3::Eigen PRIVATE atrs_solver atrs_solver_io atrs_envgen atrs_rl_env)
if(TARGET atrs_rl)
  target_link_libraries(atrs_planner PRIVATE atrs_rl)
endif()
# The deployment library uses none of the trainer's MPI: record only the libraries it calls.
target_link_options(atrs_planner PRIVATE LINKER:--as-needed)
set_target_properties(atrs_planner PROPERTIES
  EXPORT_NAME planner
  OUTPUT_NAME atrs_planner
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}
  # Installed: find LibTorch & co. where they were found at build time (system dirs on Debian).
  INSTALL_RPATH_USE_LINK_PATH TRUE)

install(TARGETS atrs_planner EXPORT atrsTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# The solver and front-end headers the public API uses (Eigen and std only). generator.hpp is
# left out: ProblemGenerator is a data-set tool, not part of the deployment library.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/solver/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(FILES
  ${PROJECT_SOURCE_DIR}/envgen/include/atrs/envgen/astar.hpp
  ${PROJECT_SOURCE_DIR}/envgen/include/atrs/envgen/corridor.hpp
  ${PROJECT_SOURCE_DIR}/envgen/include/atrs/envgen/front_end.hpp
  ${PROJECT_SOURCE_DIR}/envgen/include/atrs/envgen/maps.hpp
  ${PROJECT_SOURCE_DIR}/envgen/include/atrs/envgen/voxel_map.hpp
  ${PROJECT_SOURCE_DIR}/envgen/include/atrs/envgen/point_cloud.hpp
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/atrs/envgen)
# The torch-free MDP and built-in policy headers (PlannerOptions::rule is rl::RuleSettings).
install(FILES
  ${PROJECT_SOURCE_DIR}/rl/include/atrs/rl/env.hpp
  ${PROJECT_SOURCE_DIR}/rl/include/atrs/rl/policy.hpp
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/atrs/rl)

set(ATRS_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/atrs)
install(EXPORT atrsTargets NAMESPACE atrs:: DESTINATION ${ATRS_CMAKE_DIR})
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/atrsConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/atrsConfig.cmake
  INSTALL_DESTINATION ${ATRS_CMAKE_DIR} PATH_VARS CMAKE_INSTALL_INCLUDEDIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/atrsConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/atrsConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/atrsConfigVersion.cmake
  DESTINATION ${ATRS_CMAKE_DIR})
# The shipped policy and the bundled problem sets, so that an installed tree plans out of the box.
install(FILES ${PROJECT_SOURCE_DIR}/data/models/atrs_policy.pt ${PROJECT_SOURCE_DIR}/data/models/atrs_policy_limit.pt
        DESTINATION ${CMAKE_INSTALL_DATADIR}/atrs/models)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/data/problems/ DESTINATION ${CMAKE_INSTALL_DATADIR}/atrs/problems)
