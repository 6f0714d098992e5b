# Test and benchmark support: synthetic corridor chains and the Ipopt reference solver.
add_library(atrs_testsupport synthetic.cpp ipopt_reference.cpp ipopt_qcqp.cpp)
target_include_directories(atrs_testsupport PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/..)
target_link_libraries(atrs_testsupport PUBLIC atrs_solver PRIVATE PkgConfig::IPOPT)
