// `tangle bench --params FILE`: every built-in pipeline runs with the file's parameters, and a
// bad file is rejected before anything is written (exit 2, one stderr line naming the file and
// the field).
#include <gtest/gtest.h>

#include <filesystem>
#include <sstream>
#include <string>

#include "../scenes/test_util.h"
#include "cli_util.h"

namespace tangle {
namespace {

namespace fs = std::filesystem;
using test::CliResult;
using test::LineCount;
using test::RunCli;
using test::Slurp;
using test::WriteText;

// The `correct` column of the only data row of bench_organized.csv.
double CorrectOfOnlyRow(const fs::path& csv) {
  std::istringstream in(Slurp(csv));
  std::string header, row;
  std::getline(in, header);
  std::getline(in, row);
  std::istringstream h(header), r(row);
  std::string name, value;
  while (std::getline(h, name, ',') && std::getline(r, value, ',')) {
    if (name == "correct") return std::stod(value);
  }
  ADD_FAILURE() << "no correct column in " << header;
  return -1;
}

TEST(BenchParamsCli, BadParameterFileIsRejectedBeforeAnythingIsWritten) {
  const test::TempDir dir;
  const fs::path& scratch = dir.path();
  const fs::path out = scratch / "bench";
  const fs::path bad = scratch / "bad.json";
  WriteText(bad, R"({"joining": {"max_skew": 0}})");
  for (const fs::path& params : {bad, scratch / "missing.json"}) {
    SCOPED_TRACE(params.string());
    const CliResult r = RunCli("bench --pipelines organized --counts 1 --scenes 1 --params '" +
                                   params.string() + "' -o " + out.string(),
                               scratch);
    EXPECT_EQ(r.exit_code, 2);
    EXPECT_NE(r.err.find(params.filename().string()), std::string::npos) << r.err;
    EXPECT_EQ(LineCount(r.err), 1) << r.err;
    EXPECT_FALSE(fs::exists(out));
  }
  const CliResult r = RunCli("bench --pipelines organized --counts 1 --scenes 1 --params '" +
                                 bad.string() + "' -o " + out.string(),
                             scratch);
  EXPECT_NE(r.err.find("max_skew"), std::string::npos) << r.err;
}

// One 1-tube scene: found with the defaults; with a file asking for more inliers than the
// grid has cells, no cylinder is fitted and nothing is correct.
TEST(BenchParamsCli, EveryPipelineRunsWithTheFilesParameters) {
  const test::TempDir dir;
  const fs::path& scratch = dir.path();
  const fs::path strict = scratch / "strict.json";
  WriteText(strict, R"({"fitting": {"min_inliers": 100000000}})");
  const std::string args = "bench --pipelines organized --counts 1 --scenes 1 --repeats 1";
  const CliResult plain = RunCli(args + " -o " + (scratch / "plain").string(), scratch);
  ASSERT_EQ(plain.exit_code, 0) << plain.err;
  const CliResult with = RunCli(
      args + " --params '" + strict.string() + "' -o " + (scratch / "with").string(), scratch);
  ASSERT_EQ(with.exit_code, 0) << with.err;
  EXPECT_EQ(CorrectOfOnlyRow(scratch / "plain" / "bench_organized.csv"), 1.0);
  EXPECT_EQ(CorrectOfOnlyRow(scratch / "with" / "bench_organized.csv"), 0.0);
  EXPECT_NE(Slurp(scratch / "with" / "bench.md").find(strict.string()), std::string::npos);
}

}  // namespace
}  // namespace tangle
