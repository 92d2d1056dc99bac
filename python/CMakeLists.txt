# The Python module `sculptor` (pybind11; docs/python.md). The build tree holds an importable
# package, build/<preset>/python/sculptor/ (PYTHONPATH=build/<preset>/python); `cmake --install`
# copies it into SCULPTOR_PYTHON_INSTALL_DIR under the prefix.
#
# The interpreter is SCULPTOR_PYTHON (default /usr/bin/python3, Debian's, which has numpy), not
# the first python3 on PATH: a pyenv or venv interpreter found first would give a module built
# for other headers (or an interpreter without numpy). -DPython3_EXECUTABLE=... overrides it.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS "${SCULPTOR_PYTHON}")
  set(Python3_EXECUTABLE "${SCULPTOR_PYTHON}" CACHE FILEPATH "Python interpreter of the Python module")
endif()
find_package(Python3 3.8 COMPONENTS Interpreter Development.Module QUIET)
# pybind11 uses the Python3 found above (its FindPython mode) instead of searching again.
find_package(pybind11 2.6 CONFIG QUIET)
if(NOT Python3_Development.Module_FOUND OR NOT pybind11_FOUND)
  set(missing "")
  if(NOT Python3_Development.Module_FOUND)
    list(APPEND missing "the Python headers for ${Python3_EXECUTABLE} (python3-dev)")
  endif()
  if(NOT pybind11_FOUND)
    list(APPEND missing "pybind11 (pybind11-dev)")
  endif()
  list(JOIN missing " and " missing)
  message(STATUS "sculptor: the Python module is skipped: ${missing} not found "
                 "(scripts/install-deps.sh installs them; -DSCULPTOR_BUILD_PYTHON=OFF hides this message)")
  set(SCULPTOR_PYTHON_MODULE_BUILT OFF PARENT_SCOPE)
  return()
endif()
message(STATUS "sculptor: the Python module is built for ${Python3_EXECUTABLE} (Python ${Python3_VERSION}, "
               "pybind11 ${pybind11_VERSION})")

# A shared object links the static module libraries, so they are compiled position-independent.
# -fno-semantic-interposition keeps GCC inlining and calling our functions directly, as in a
# non-PIC build (nothing interposes the libraries' symbols).
foreach(m IN LISTS SCULPTOR_INSTALLED_MODULES)
  set_target_properties(sculptor_${m} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(sculptor_${m} PRIVATE -fno-semantic-interposition)
  endif()
endforeach()

set(package_dir ${CMAKE_CURRENT_BINARY_DIR}/sculptor)
file(GLOB binding_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
pybind11_add_module(sculptor_python MODULE ${binding_sources})
target_link_libraries(sculptor_python PRIVATE sculptor::api)
set_target_properties(sculptor_python PROPERTIES OUTPUT_NAME _sculptor LIBRARY_OUTPUT_DIRECTORY ${package_dir})
target_compile_definitions(sculptor_python PRIVATE SCULPTOR_VERSION="${PROJECT_VERSION}")

# The pure-Python files beside the compiled module (copied again when they change).
set(package_files __init__.py __init__.pyi py.typed)
foreach(f IN LISTS package_files)
  configure_file(sculptor/${f} ${package_dir}/${f} COPYONLY)
endforeach()

set(SCULPTOR_PYTHON_INSTALL_DIR "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages"
    CACHE STRING "Where `cmake --install` puts the Python package, relative to the prefix")
install(TARGETS sculptor_python LIBRARY DESTINATION ${SCULPTOR_PYTHON_INSTALL_DIR}/sculptor COMPONENT python)
list(TRANSFORM package_files PREPEND ${package_dir}/)
install(FILES ${package_files} DESTINATION ${SCULPTOR_PYTHON_INSTALL_DIR}/sculptor COMPONENT python)

set(SCULPTOR_PYTHON_MODULE_BUILT ON PARENT_SCOPE)
set(SCULPTOR_PYTHON_PACKAGE_DIR ${CMAKE_CURRENT_BINARY_DIR} PARENT_SCOPE)
