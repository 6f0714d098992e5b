# atrs_rl_env: the re-splitting MDP and the torch-free policies (none, heuristic). The networks,
# TD3 and TorchScript export (atrs_rl, the only LibTorch user) build on it.
add_library(atrs_rl_env src/env.cpp src/policy.cpp src/train_settings.cpp src/credit.cpp)
add_library(atrs::rl_env ALIAS atrs_rl_env)
target_include_directories(atrs_rl_env PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(atrs_rl_env PUBLIC atrs_solver PRIVATE atrs_solver_io nlohmann_json::nlohmann_json)

# atrs_rl: networks and TD3 (LibTorch, found in the root CMakeLists so that its imported targets
# are visible everywhere). The only library that includes torch headers.
if(ATRS_WITH_TORCH)
  add_library(atrs_rl src/networks.cpp src/td3.cpp src/trainer.cpp src/torchscript_policy.cpp src/direct_actor.cpp src/policy_factory.cpp
  src/evaluation.cpp)
  add_library(atrs::rl ALIAS atrs_rl)
  find_package(OpenMP REQUIRED)
  find_package(BLAS REQUIRED)  # the direct actor's sgemm: the BLAS LibTorch uses (OpenBLAS, libopenblas-dev)
  target_link_libraries(atrs_rl PUBLIC atrs_rl_env ${TORCH_LIBRARIES} PRIVATE atrs_solver_io atrs_dist OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json BLAS::BLAS ${CMAKE_DL_LIBS})
  # Torch headers trip -Wpedantic/-Wextra; keep our warnings for our code only.
  target_compile_options(atrs_rl PRIVATE -Wno-unused-parameter)
endif()
