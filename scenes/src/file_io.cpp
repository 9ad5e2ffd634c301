#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "tangle/scenes/error.h"
#include "tangle/scenes/io.h"

namespace tangle {

std::string ReadFile(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string() + ": no such file");
  if (fs::is_directory(path, ec)) throw InputError(path.string() + ": is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string() + ": cannot open for reading: " + std::strerror(errno));
  std::ostringstream os;
  os << in.rdbuf();
  if (in.bad()) throw InputError(path.string() + ": read error");
  return os.str();
}

AtomicFileWriter::AtomicFileWriter(const fs::path& path) : path_(path) {
  const fs::path dir = path.has_parent_path() ? path.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) {
    throw InputError(path.string() + ": folder " + dir.string() + " does not exist");
  }
  // Unique temporary name in the same folder (same file system, so rename is atomic).
  static std::atomic<unsigned> counter{0};
  tmp_ = dir / ("." + path.filename().string() + ".tmp." + std::to_string(::getpid()) + "." +
                std::to_string(counter++));
  fd_ = ::open(tmp_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) {
    const int err = errno;
    if (err == EACCES || err == EROFS || err == EPERM) {
      throw InputError(path.string() + ": folder is not writable: " + std::strerror(err));
    }
    throw std::runtime_error(path.string() + ": cannot create: " + std::strerror(err));
  }
  buffer_.reset(new char[kBufferBytes]);
  capacity_ = kBufferBytes;
}

AtomicFileWriter::~AtomicFileWriter() {
  if (fd_ >= 0) ::close(fd_);
  if (!committed_) ::unlink(tmp_.c_str());
}

void AtomicFileWriter::WriteAll(const char* data, std::size_t size) {
  std::size_t written = 0;
  while (written < size) {
    const ssize_t n = ::write(fd_, data + written, size - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(path_.string() + ": write failed: " + std::strerror(errno));
    }
    written += static_cast<std::size_t>(n);
  }
}

void AtomicFileWriter::Append(const void* data, std::size_t size) {
  if (used_ + size > capacity_) Flush();
  if (size >= capacity_) {
    WriteAll(static_cast<const char*>(data), size);
    return;
  }
  std::memcpy(buffer_.get() + used_, data, size);
  used_ += size;
}

char* AtomicFileWriter::Reserve(std::size_t size) {
  if (used_ + size > capacity_) Flush();
  if (size > capacity_) {
    buffer_.reset(new char[size]);
    capacity_ = size;
  }
  char* at = buffer_.get() + used_;
  used_ += size;
  return at;
}

void AtomicFileWriter::Unreserve(std::size_t size) { used_ -= std::min(size, used_); }

void AtomicFileWriter::Flush() {
  WriteAll(buffer_.get(), used_);
  used_ = 0;
}

void AtomicFileWriter::Commit() {
  Flush();
  const int fd = fd_;
  fd_ = -1;
  if (::close(fd) != 0) {
    throw std::runtime_error(path_.string() + ": write failed on close: " + std::strerror(errno));
  }
  std::error_code ec;
  fs::rename(tmp_, path_, ec);
  if (ec) throw std::runtime_error(path_.string() + ": cannot rename into place: " + ec.message());
  committed_ = true;
}

void WriteFileAtomic(const fs::path& path, const std::string& bytes) {
  AtomicFileWriter file(path);
  file.Append(bytes.data(), bytes.size());
  file.Commit();
}

}  // namespace tangle
