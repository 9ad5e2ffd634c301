# Test support shared by the test suites and the benchmarks; never part of the libraries or
# the installed package. Included as "support/<name>.h".
add_library(tangle_test_support STATIC analytic_cloud.cpp)
target_include_directories(tangle_test_support PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_link_libraries(tangle_test_support PUBLIC tangle::scenes tangle::perception)
tangle_target_warnings(tangle_test_support)
