# Python package `atrs`: the pure-Python files of python/atrs/ and the pybind11 extension
# atrs._atrs (Debian's pybind11-dev), assembled in build/python/atrs/ (importable with
# PYTHONPATH=build/python). `pip install .` (pyproject.toml, python/build_backend/) builds this
# target and packs that directory into a wheel; `cmake --install` puts it into the interpreter's
# dist-packages under the install prefix (ATRS_PYTHON_INSTALL_DIR).
# Debian's interpreter (the one python3-numpy and the scripts use), unless the user chooses one.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 COMPONENTS Interpreter Development REQUIRED)
find_package(pybind11 CONFIG REQUIRED)
set(ATRS_PYTHON_EXECUTABLE ${Python3_EXECUTABLE} CACHE INTERNAL "interpreter the module is built for (tests)")
pybind11_add_module(atrs_python NO_EXTRAS atrs_module.cpp)  # NO_EXTRAS: no LTO (a slow link)
set_target_properties(atrs_python PROPERTIES OUTPUT_NAME _atrs LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python/atrs)
# The package's Python files, stubs and py.typed marker next to the extension (copied on every build).
file(GLOB ATRS_PYTHON_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/atrs/*.py ${CMAKE_CURRENT_SOURCE_DIR}/atrs/*.pyi
     ${CMAKE_CURRENT_SOURCE_DIR}/atrs/py.typed)
add_custom_command(TARGET atrs_python POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${ATRS_PYTHON_FILES} ${PROJECT_BINARY_DIR}/python/atrs/
  COMMENT "Assembling the atrs package in ${PROJECT_BINARY_DIR}/python/atrs")
# The shipped policies go with the package (atrs.shipped_policy()).
set(ATRS_PYTHON_MODELS ${PROJECT_SOURCE_DIR}/data/models/atrs_policy.pt ${PROJECT_SOURCE_DIR}/data/models/atrs_policy_limit.pt)
add_custom_target(atrs_python_files ALL
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${ATRS_PYTHON_FILES} ${PROJECT_BINARY_DIR}/python/atrs/
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/python/atrs/models
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${ATRS_PYTHON_MODELS} ${PROJECT_BINARY_DIR}/python/atrs/models/
  DEPENDS ${ATRS_PYTHON_FILES} ${ATRS_PYTHON_MODELS} atrs_python)
# The planner's objects and the static libraries, as the `atrs` tool links them (one copy of each).
target_link_libraries(atrs_python PRIVATE atrs_planner_objects atrs_solver atrs_solver_io atrs_envgen atrs_rl_env atrs_rl)
execute_process(COMMAND ${Python3_EXECUTABLE} -c
                  "import sysconfig; print(sysconfig.get_path('platlib', 'posix_prefix', {'base': '', 'platbase': ''}).lstrip('/'))"
                OUTPUT_VARIABLE _atrs_py_dir OUTPUT_STRIP_TRAILING_WHITESPACE)
set(ATRS_PYTHON_INSTALL_DIR "${_atrs_py_dir}" CACHE STRING "Install directory of the atrs module, relative to the prefix")
install(TARGETS atrs_python LIBRARY DESTINATION ${ATRS_PYTHON_INSTALL_DIR}/atrs)
install(FILES ${ATRS_PYTHON_FILES} DESTINATION ${ATRS_PYTHON_INSTALL_DIR}/atrs)
install(FILES ${ATRS_PYTHON_MODELS} DESTINATION ${ATRS_PYTHON_INSTALL_DIR}/atrs/models)
