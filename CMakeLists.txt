cmake_minimum_required(VERSION 3.20)
project(tangle VERSION 0.1.0 LANGUAGES C CXX)

# A default build type only when none was given.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Tests, benchmarks and the Python module are for tangle's own build; a project that adds
# tangle with add_subdirectory or FetchContent gets the libraries only.
option(TANGLE_WERROR "Treat compiler warnings as errors" OFF)
option(TANGLE_BUILD_TESTS "Build the GoogleTest suites" ${PROJECT_IS_TOP_LEVEL})
option(TANGLE_BUILD_BENCHMARKS "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
option(TANGLE_BUILD_PYTHON "Build the Python module (needs pybind11)" ${PROJECT_IS_TOP_LEVEL})
set(TANGLE_LEAO_DIR ${CMAKE_CURRENT_SOURCE_DIR}/../shared/datasets/leao2022 CACHE PATH
    "Leão et al. 2022 dataset folder; the tests that read it skip themselves when it is absent")

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(TangleWarnings)
include(TangleSanitize)
include(TangleDependencies)

set(TANGLE_ASSETS_DIR ${CMAKE_CURRENT_SOURCE_DIR}/assets)
set(TANGLE_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
include(TangleData)

add_subdirectory(scenes)
add_subdirectory(sim)
add_subdirectory(perception)
add_subdirectory(picking)
if(TANGLE_BUILD_TESTS OR TANGLE_BUILD_BENCHMARKS)
  add_subdirectory(tests/support)
endif()
add_subdirectory(tools)
include(TangleInstall)

if(TANGLE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TANGLE_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()
if(TANGLE_BUILD_PYTHON)
  add_subdirectory(python)
endif()
