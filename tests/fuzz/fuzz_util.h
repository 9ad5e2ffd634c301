#pragma once
// Shared by the libFuzzer harnesses of tests/fuzz (docs/fuzzing.md). A harness feeds one input
// to one reader of outside data. The reader may accept it or reject it with tangle::InputError
// (the CLI's exit-2 path); anything else — another exception, a crash, a hang, a leak, a
// sanitizer report — is a finding. Exceptions other than InputError are left to escape: the
// uncaught exception aborts and libFuzzer saves the input.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "tangle/scenes/cloud.h"
#include "tangle/scenes/error.h"

namespace tangle::fuzz {

inline std::string AsText(const std::uint8_t* data, std::size_t size) {
  return std::string(reinterpret_cast<const char*>(data), size);
}

/// A finding that is not a crash: print why and abort, so that libFuzzer keeps the input.
[[noreturn]] inline void Finding(const std::string& what) {
  std::fprintf(stderr, "tangle fuzz finding: %s\n", what.c_str());
  std::abort();
}

/// Runs `parse`; an InputError is a clean rejection (false), success is true.
template <typename Parse>
bool AcceptsOrRejects(Parse&& parse) {
  try {
    parse();
    return true;
  } catch (const InputError&) {
    return false;
  }
}

/// Reads `text` with `parse(text, source)`; when it is accepted, writes the result with
/// `write` and reads that again: a reader must accept what tangle itself writes.
template <typename Parse, typename Write>
void CheckRereadsItsOutput(const std::string& text, Parse&& parse, Write&& write,
                           const std::string& what) {
  std::string written;
  try {
    written = write(parse(text, "fuzz input"));
  } catch (const InputError&) {
    return;
  }
  try {
    parse(written, "rewritten input");
  } catch (const InputError& e) {
    Finding(what + ": rejects its own output: " + e.what());
  }
}

/// What every accepted cloud must be (tangle/scenes/cloud.h).
inline void CheckCloudContract(const Cloud& cloud, const std::string& what) {
  if (cloud.empty()) Finding(what + ": accepted an empty cloud");
  if (!cloud.labels.empty() && cloud.labels.size() != cloud.size()) {
    Finding(what + ": labels and points differ in count");
  }
  if (cloud.IsOrganized()) return;
  if (cloud.height != 1 || static_cast<std::size_t>(cloud.width) != cloud.size()) {
    Finding(what + ": unorganized cloud with width x height != size");
  }
  for (const auto& p : cloud.points) {
    if (!p.allFinite()) Finding(what + ": non-finite point in an unorganized cloud");
  }
}

/// A file with a fixed name per process (the readers that take a path dispatch on its
/// extension), rewritten for every input and removed at exit. It lives in $TMPDIR if set,
/// else in /dev/shm (memory) when there is one: on this project's machine a rewrite on disk
/// made the PLY harness 6.5x slower (docs/fuzzing.md, "Measurements").
class ScratchFile {
 public:
  explicit ScratchFile(const std::string& extension)
      : path_(Folder() / ("tangle_fuzz_" + std::to_string(::getpid()) + extension)) {}
  ~ScratchFile() {
    std::error_code ec;
    std::filesystem::remove(path_, ec);
  }
  ScratchFile(const ScratchFile&) = delete;
  ScratchFile& operator=(const ScratchFile&) = delete;

  const std::filesystem::path& Write(const std::uint8_t* data, std::size_t size) {
    std::ofstream out(path_, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
    out.close();
    if (!out) Finding("cannot write the scratch file " + path_.string());
    return path_;
  }

 private:
  static std::filesystem::path Folder() {
    std::error_code ec;
    if (std::getenv("TMPDIR") == nullptr && std::filesystem::is_directory("/dev/shm", ec)) {
      return "/dev/shm";
    }
    return std::filesystem::temp_directory_path();
  }
  std::filesystem::path path_;
};

}  // namespace tangle::fuzz
