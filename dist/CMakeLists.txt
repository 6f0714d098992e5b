# atrs_dist: the process group of a distributed run (MPI, Debian's OpenMPI). Without MPI (or
# ATRS_WITH_MPI=OFF) it is a one-process stub with the same interface, so nothing else changes.
add_library(atrs_dist src/comm.cpp)
add_library(atrs::dist ALIAS atrs_dist)
target_include_directories(atrs_dist PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
if(ATRS_WITH_MPI)
  find_package(MPI REQUIRED COMPONENTS CXX)  # found by the top level
  target_link_libraries(atrs_dist PRIVATE MPI::MPI_CXX)
  target_compile_definitions(atrs_dist PRIVATE ATRS_HAVE_MPI=1)
endif()
