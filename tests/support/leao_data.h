#pragma once
// The Leão et al. 2022 dataset (CMake cache variable TANGLE_LEAO_DIR, by default
// ../shared/datasets/leao2022 beside the sources). Tests that read it call
// TANGLE_REQUIRE_LEAO() first: without the data they are skipped with the path in the message,
// never failed and never silently passed.
#include <gtest/gtest.h>

#include <filesystem>

namespace tangle::test {

inline std::filesystem::path LeaoDir() { return TANGLE_LEAO_DIR; }
inline bool HaveLeao() {
  std::error_code ec;
  return std::filesystem::is_directory(LeaoDir(), ec);
}

}  // namespace tangle::test

#define TANGLE_REQUIRE_LEAO()                                                             \
  if (!::tangle::test::HaveLeao())                                                        \
  GTEST_SKIP() << "Leão 2022 dataset not found at " << ::tangle::test::LeaoDir().string() \
               << " (configure with -DTANGLE_LEAO_DIR=...)"
