# Python module `atrs` (pybind11 from Debian's pybind11-dev). Built into build/python/, importable
# with PYTHONPATH=build/python; `cmake --install` puts it into the interpreter's dist-packages
# under the install prefix (ATRS_PYTHON_INSTALL_DIR).
# Debian's interpreter (the one python3-numpy and the scripts use), unless the user chooses one.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
set(ATRS_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL "interpreter the module is built for (tests)")
pybind11_add_module(atrs_python NO_EXTRAS atrs_module.cpp)  # NO_EXTRAS: no LTO (a slow link)
set_target_properties(atrs_python PROPERTIES OUTPUT_NAME atrs LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python)
# The planner's objects and the static libraries, as the `atrs` tool links them (one copy of each).
target_link_libraries(atrs_python PRIVATE atrs_planner_objects atrs_solver atrs_solver_io atrs_envgen atrs_rl_env atrs_rl)
execute_process(COMMAND ${Python3_EXECUTABLE} -c
                  "import sysconfig; print(sysconfig.get_path('platlib', 'posix_prefix', {'base': '', 'platbase': ''}).lstrip('/'))"
                OUTPUT_VARIABLE _atrs_py_dir OUTPUT_STRIP_TRAILING_WHITESPACE)
set(ATRS_PYTHON_INSTALL_DIR "${_atrs_py_dir}" CACHE STRING "Install directory of the atrs module, relative to the prefix")
install(TARGETS atrs_python LIBRARY DESTINATION ${ATRS_PYTHON_INSTALL_DIR})
