add_executable(atrs_bench_solver bench_solver.cpp)
target_link_libraries(atrs_bench_solver PRIVATE atrs_solver atrs_solver_io atrs_testsupport)

add_executable(atrs_make_example_chains make_example_chains.cpp)
target_link_libraries(atrs_make_example_chains PRIVATE atrs_solver_io atrs_testsupport)

add_executable(atrs_bench_penalties bench_penalties.cpp)
target_link_libraries(atrs_bench_penalties PRIVATE atrs_solver atrs_solver_io atrs_testsupport)

add_executable(atrs_bench_split bench_split.cpp)
target_link_libraries(atrs_bench_split PRIVATE atrs_rl_env atrs_solver_io)
add_executable(atrs_bench_policies bench_policies.cpp)
target_link_libraries(atrs_bench_policies PRIVATE atrs_rl_env atrs_solver_io)

if(TARGET atrs_rl)
  add_executable(atrs_bench_inference bench_inference.cpp)
  target_link_libraries(atrs_bench_inference PRIVATE atrs_rl)
  add_executable(atrs_bench_td3 bench_td3.cpp)
  target_link_libraries(atrs_bench_td3 PRIVATE atrs_rl)
endif()

if(TARGET atrs_planner_objects)
  # Replanner soak: thousands of cycles on a changing map, latency and resident memory per window.
  add_executable(atrs_bench_soak bench_soak.cpp)
  target_link_libraries(atrs_bench_soak PRIVATE atrs_planner_objects atrs_envgen)
endif()

add_executable(atrs_bench_stopping bench_stopping.cpp)
target_link_libraries(atrs_bench_stopping PRIVATE atrs_solver atrs_solver_io atrs_testsupport nlohmann_json::nlohmann_json)

if(TARGET atrs_rl AND ATRS_WITH_MPI)
  # MPI against c10d/Gloo on distributed training's messages (mpirun -np 2 atrs_bench_dist).
  add_executable(atrs_bench_dist bench_dist.cpp)
  target_link_libraries(atrs_bench_dist PRIVATE atrs_rl atrs_dist)
  find_path(GLOO_INCLUDE_DIR gloo/context.h)
  if(GLOO_INCLUDE_DIR)
    target_compile_definitions(atrs_bench_dist PRIVATE ATRS_BENCH_GLOO USE_C10D_GLOO USE_DISTRIBUTED)
    target_include_directories(atrs_bench_dist PRIVATE ${GLOO_INCLUDE_DIR})
  endif()
endif()

# Where a polished solve's time goes, per bundled set (setup, ADMM, refinement rounds and iterations).
add_executable(atrs_bench_polish bench_polish.cpp)
target_link_libraries(atrs_bench_polish PRIVATE atrs_solver atrs_solver_io)
# ATRS against Ipopt and cvxopt on the same sampled problem (scripts/bench_peers.sh).
add_executable(atrs_bench_peers bench_peers.cpp)
target_link_libraries(atrs_bench_peers PRIVATE atrs_solver atrs_solver_io atrs_testsupport nlohmann_json::nlohmann_json)
