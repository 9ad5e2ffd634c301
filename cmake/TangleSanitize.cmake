# Sanitizer and fuzzing builds (docs/fuzzing.md).
#
# TANGLE_SANITIZE: AddressSanitizer + UndefinedBehaviorSanitizer on every target of the build,
# stopping at the first report (-fno-sanitize-recover=all; ASan halts on its own). Applied
# directory-wide rather than per target because a sanitizer must see the whole process: the
# libraries, the test executables and the `tangle` program alike. -O1 and no -g keep the
# compile time of the PCL-heavy files down (docs/fuzzing.md, "Measurements").
#
# TANGLE_FUZZ: the libFuzzer harnesses of tests/fuzz (clang only). It implies TANGLE_SANITIZE,
# since a harness is only as good as the errors its sanitizers can see, and adds coverage
# instrumentation (-fsanitize=fuzzer-no-link) to the two libraries the parsers live in.
option(TANGLE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TANGLE_FUZZ "Build the libFuzzer harnesses of tests/fuzz (clang; implies TANGLE_SANITIZE)"
       OFF)

if(TANGLE_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "TANGLE_FUZZ needs clang (libFuzzer); configure with "
                        "-DCMAKE_CXX_COMPILER=clang++-15 -DCMAKE_C_COMPILER=clang-15, "
                        "got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  if(NOT TANGLE_SANITIZE)
    message(STATUS "TANGLE_FUZZ implies TANGLE_SANITIZE: turning it on")
    set(TANGLE_SANITIZE ON CACHE BOOL "Build with AddressSanitizer and UndefinedBehaviorSanitizer"
        FORCE)
  endif()
endif()

if(TANGLE_SANITIZE)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    message(FATAL_ERROR "TANGLE_SANITIZE needs GCC or clang, got ${CMAKE_CXX_COMPILER_ID}")
  endif()
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all
                      -fno-omit-frame-pointer -O1)
  add_link_options(-fsanitize=address,undefined)
  # Under ASan, Eigen stops trusting malloc's 16-byte alignment and switches to its own
  # aligned allocator, while Debian's PCL was built with plain malloc: Eigen objects crossing
  # the library boundary are then freed by the wrong allocator (dependencies.md, "Pitfalls").
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()
