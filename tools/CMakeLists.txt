# The libraries behind the `tangle` program (static, not installed): report/ writes the HTML
# pages of a scene and the index pages of a bench or sweep; batch/ runs datasets and sweeps and
# exports datasets to the BOP layout.
file(GLOB TANGLE_REPORT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/report/src/*.cpp)
add_library(tangle_report STATIC ${TANGLE_REPORT_SOURCES})
target_include_directories(tangle_report PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/report/include)
target_link_libraries(tangle_report PUBLIC tangle::scenes tangle::perception
                      PRIVATE nlohmann_json::nlohmann_json)
tangle_target_warnings(tangle_report)

file(GLOB TANGLE_BATCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/batch/src/*.cpp)
add_library(tangle_batch STATIC ${TANGLE_BATCH_SOURCES})
target_include_directories(tangle_batch PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/batch/include)
target_link_libraries(tangle_batch PUBLIC tangle::scenes tangle::sim tangle::perception TBB::tbb
                      PRIVATE tangle_report nlohmann_json::nlohmann_json)
target_compile_definitions(tangle_batch PRIVATE TANGLE_VERSION="${PROJECT_VERSION}")
tangle_target_warnings(tangle_batch)

# The `tangle` command-line program. Each subcommand lives in its own cmd_*.cpp and registers
# itself with CLI11 in main.cpp; the files there parse options, call the libraries and print.
file(GLOB TANGLE_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tangle/*.cpp)
add_executable(tangle ${TANGLE_CLI_SOURCES})
target_link_libraries(tangle PRIVATE tangle_batch tangle_report tangle::scenes tangle::sim
                      tangle::perception tangle::picking CLI11::CLI11
                      nlohmann_json::nlohmann_json TBB::tbb)
target_compile_definitions(tangle PRIVATE TANGLE_VERSION="${PROJECT_VERSION}")
tangle_target_warnings(tangle)

# Regenerates perception/params/paper.json from the defaults; a program, never a test.
add_executable(tangle_update_params EXCLUDE_FROM_ALL ${CMAKE_CURRENT_SOURCE_DIR}/update_params.cpp)
target_link_libraries(tangle_update_params PRIVATE tangle::scenes tangle::perception)
target_compile_definitions(tangle_update_params PRIVATE TANGLE_SOURCE_DIR="${TANGLE_SOURCE_DIR}")
tangle_target_warnings(tangle_update_params)

# Joins of the organized pipeline against the ground truth, as CSV (docs/full_bins.md); a
# development tool, never a test.
add_executable(tangle_join_audit EXCLUDE_FROM_ALL ${CMAKE_CURRENT_SOURCE_DIR}/join_audit.cpp)
target_link_libraries(tangle_join_audit PRIVATE tangle::scenes tangle::perception)
tangle_target_warnings(tangle_join_audit)

# Why bin-clearing picks fail, against the entanglement truth, as CSV (docs/picking.md); a
# development tool, never a test.
add_executable(tangle_pick_audit EXCLUDE_FROM_ALL ${CMAKE_CURRENT_SOURCE_DIR}/pick_audit.cpp)
target_link_libraries(tangle_pick_audit PRIVATE tangle::scenes tangle::picking)
tangle_target_warnings(tangle_pick_audit)

if(TANGLE_BUILD_BENCHMARKS)
  file(GLOB TANGLE_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*_bench.cpp)
  foreach(src ${TANGLE_BENCH_SOURCES})
    get_filename_component(name ${src} NAME_WE)
    add_executable(${name} ${src})
    target_link_libraries(${name} PRIVATE tangle::scenes tangle::sim tangle::perception tangle::picking
                          tangle_test_support benchmark::benchmark TBB::tbb)
    target_compile_definitions(${name} PRIVATE TANGLE_SOURCE_DIR="${TANGLE_SOURCE_DIR}")
    tangle_target_warnings(${name})
  endforeach()
endif()
