find_package(CLI11 REQUIRED)
add_executable(atrs atrs_main.cpp cmd_plan.cpp cmd_config.cpp cmd_generate.cpp)
target_link_libraries(atrs PRIVATE atrs_solver atrs_solver_io atrs_envgen atrs_rl_env CLI11::CLI11)
