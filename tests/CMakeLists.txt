find_package(Catch2 2 REQUIRED)
include(Catch)

add_executable(atrs_tests
  main.cpp
  test_polynomial.cpp
  test_cadmm.cpp
  test_oracles.cpp
  test_io.cpp
  test_envgen_maps.cpp
  test_envgen.cpp
  test_rl_env.cpp
  test_bad_input.cpp
  test_robustness.cpp
  test_stopping.cpp
  test_knot_qp.cpp
  test_credit.cpp)
target_link_libraries(atrs_tests PRIVATE atrs_solver atrs_solver_io atrs_envgen atrs_rl_env atrs_testsupport Catch2::Catch2 nlohmann_json::nlohmann_json)
# test_knot_qp.cpp tests the solver-internal knot QP (solver/src/knot_qp.hpp).
target_include_directories(atrs_tests PRIVATE ${PROJECT_SOURCE_DIR}/solver/src)
target_compile_definitions(atrs_tests PRIVATE ATRS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ATRS_BINARY="$<TARGET_FILE:atrs>")
add_dependencies(atrs_tests atrs)  # test_bad_input.cpp runs the tool
catch_discover_tests(atrs_tests)

if(TARGET atrs_rl)
  # LibTorch tests in their own binary: the main suite stays torch-free and fast to build.
  add_executable(atrs_rl_tests main.cpp test_rl_networks.cpp test_rl_train.cpp test_cli_rl.cpp)
  target_link_libraries(atrs_rl_tests PRIVATE atrs_rl atrs_solver_io Catch2::Catch2 nlohmann_json::nlohmann_json)
  target_compile_definitions(atrs_rl_tests PRIVATE ATRS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ATRS_BINARY="$<TARGET_FILE:atrs>")
  add_dependencies(atrs_rl_tests atrs)
  catch_discover_tests(atrs_rl_tests)
endif()

if(TARGET atrs_planner AND TARGET atrs_rl)
  # The deployment library as users link it: the shared atrs::planner only.
  add_executable(atrs_planner_tests main.cpp test_planner.cpp)
  target_link_libraries(atrs_planner_tests PRIVATE atrs::planner Catch2::Catch2 nlohmann_json::nlohmann_json)
  target_include_directories(atrs_planner_tests PRIVATE ${PROJECT_SOURCE_DIR}/rl/include)
  target_compile_definitions(atrs_planner_tests PRIVATE ATRS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ATRS_BINARY="$<TARGET_FILE:atrs>")
  add_dependencies(atrs_planner_tests atrs)
  catch_discover_tests(atrs_planner_tests)

  # cmake --install of this build tree, then examples/minimal configured and built against it.
  add_test(NAME install_and_build_example
    COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/install_example.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
            ${PROJECT_BINARY_DIR}/install_example_test "${CMAKE_CXX_FLAGS}" "${CMAKE_EXE_LINKER_FLAGS}")
  set_tests_properties(install_and_build_example PROPERTIES TIMEOUT 600)
endif()

if(TARGET atrs_python)
  # The Python module against the CLI and the C++ episode loop (tests/python/test_atrs.py).
  add_test(NAME python_bindings
    COMMAND ${ATRS_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_atrs.py
            ${PROJECT_BINARY_DIR}/python $<TARGET_FILE:atrs> ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_bindings PROPERTIES TIMEOUT 300)
  # The Gymnasium-style environments against their spaces and run_episode (tests/python/test_env.py).
  add_test(NAME python_env
    COMMAND ${ATRS_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_env.py
            ${PROJECT_BINARY_DIR}/python ${PROJECT_SOURCE_DIR})
  set_tests_properties(python_env PROPERTIES TIMEOUT 300)
  # pip install . into a fresh venv, docstrings, stubs against the README (tests/python/test_install.py).
  add_test(NAME python_install
    COMMAND ${ATRS_PYTHON_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/python/test_install.py
            ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  set_tests_properties(python_install PROPERTIES TIMEOUT 600)
endif()

if(ATRS_WITH_MPI AND TARGET atrs_rl)
  # mpirun -np K atrs ... against the single-process run (tests/test_mpi.cpp).
  add_executable(atrs_mpi_tests main.cpp test_mpi.cpp)
  target_link_libraries(atrs_mpi_tests PRIVATE atrs_rl Catch2::Catch2 nlohmann_json::nlohmann_json)
  target_compile_definitions(atrs_mpi_tests PRIVATE ATRS_SOURCE_DIR="${PROJECT_SOURCE_DIR}" ATRS_BINARY="$<TARGET_FILE:atrs>"
                             ATRS_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(atrs_mpi_tests atrs)
  catch_discover_tests(atrs_mpi_tests PROPERTIES TIMEOUT 600)
endif()

# catch_discover_tests cuts a test name at ';' and the cut name matches no test case, so such a
# test would "pass" without running: none may have one.
add_test(NAME test_names_have_no_semicolon
  COMMAND sh -c "! grep -n 'TEST_CASE(\"[^\"]*;' ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp")
