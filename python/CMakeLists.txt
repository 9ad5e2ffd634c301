# The Python module `tangle` (pybind11): build/python/tangle/ holds the package (the
# extension _core plus the pure-Python files, copied), importable with
# PYTHONPATH=build/python; tools/setup.sh makes python3 find it. Built against Debian's
# /usr/bin/python3 (3.11) unless Python_EXECUTABLE is given.
if(NOT DEFINED Python_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python 3.8 COMPONENTS Interpreter Development.Module)
if(Python_FOUND)
  execute_process(COMMAND ${Python_EXECUTABLE} -c "import pybind11; print(pybind11.get_cmake_dir())"
                  OUTPUT_VARIABLE TANGLE_PYBIND11_DIR OUTPUT_STRIP_TRAILING_WHITESPACE
                  ERROR_QUIET)
endif()
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 CONFIG QUIET HINTS ${TANGLE_PYBIND11_DIR})
if(NOT pybind11_FOUND OR NOT Python_FOUND)
  message(WARNING "tangle: pybind11 or the Python headers not found (Debian: python3-pybind11 "
                  "python3-dev); the Python module is not built")
  return()
endif()

# A shared object links the libraries, so they need position-independent code.
set_target_properties(tangle_sim tangle_perception PROPERTIES POSITION_INDEPENDENT_CODE ON)

set(TANGLE_PY_DIR ${CMAKE_BINARY_DIR}/python/tangle)
pybind11_add_module(tangle_python MODULE NO_EXTRAS src/module.cpp)
target_link_libraries(tangle_python PRIVATE tangle::scenes tangle::sim tangle::perception TBB::tbb)
target_compile_definitions(tangle_python PRIVATE TANGLE_VERSION="${PROJECT_VERSION}")
set_target_properties(tangle_python PROPERTIES OUTPUT_NAME _core LIBRARY_OUTPUT_DIRECTORY ${TANGLE_PY_DIR})
tangle_target_warnings(tangle_python)

set(TANGLE_PY_FILES __init__.py __init__.pyi py.typed)
foreach(f ${TANGLE_PY_FILES})
  add_custom_command(TARGET tangle_python POST_BUILD
                     COMMAND ${CMAKE_COMMAND} -E copy_if_different
                             ${CMAKE_CURRENT_SOURCE_DIR}/tangle/${f} ${TANGLE_PY_DIR}/${f})
endforeach()
set(TANGLE_PYTHON_PATH ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "folder holding the tangle package")

if(TANGLE_BUILD_TESTS)
  # pytest returns 5 when it collects no test: that must fail, not pass.
  # One CTest test per file, so that ctest -j2 runs them side by side.
  file(GLOB TANGLE_PY_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.py)
  foreach(test_file ${TANGLE_PY_TESTS})
    get_filename_component(name ${test_file} NAME_WE)
    add_test(NAME python.${name}
             COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${test_file})
    set_tests_properties(python.${name} PROPERTIES LABELS python TIMEOUT 900
                         ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;TANGLE_BIN=$<TARGET_FILE:tangle>;TANGLE_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  endforeach()
endif()
