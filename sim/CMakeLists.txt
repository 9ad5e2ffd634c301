# Producing data: tube generators, Bullet settling, Embree sensor. Bullet and Embree are
# private: their headers appear only in src/*.cpp. Never PCL here.
file(GLOB TANGLE_SIM_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(tangle_sim ${TANGLE_SIM_SOURCES})
add_library(tangle::sim ALIAS tangle_sim)
target_include_directories(tangle_sim PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>)
target_link_libraries(tangle_sim PUBLIC tangle::scenes
                      PRIVATE tangle::bullet embree TBB::tbb TinyGLTF::TinyGLTF
                              nlohmann_json::nlohmann_json)
tangle_target_warnings(tangle_sim)
# The sensor's ray-capsule kernels run 16 rays at once in SIMD registers (sensor.cpp). GCC
# vectorizes their square roots and selects only without errno and FP-trap semantics, which
# change no result; contraction into FMA would (and differ between CPUs), so it is off.
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set_source_files_properties(src/sensor.cpp PROPERTIES
                              COMPILE_OPTIONS "-fno-math-errno;-fno-trapping-math;-ffp-contract=off")
endif()
