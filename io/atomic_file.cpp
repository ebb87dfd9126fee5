// speechface io: writing files atomically, and the small file helpers (atomic_file.h).
#include "atomic_file.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#include "platform.h"
#include "temp_file.h"

namespace speechface::io {
namespace {

[[noreturn]] void fail(const std::string& where, const std::string& what) { throw std::runtime_error(where + ": " + what); }

using platform::native_path;

}  // namespace

bool file_exists(const std::string& path) {
  std::error_code ec;
  return std::filesystem::is_regular_file(native_path(path), ec);
}

void save_model(const models::Model& model, const std::string& path) {
  const std::string bytes = models::serialize_model(model);
  AtomicFile file(path, AtomicFile::Mode::kBinary);
  file.stream().write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  file.commit();
}

AtomicFile::AtomicFile(std::string path, Mode mode) : path_(std::move(path)), tmp_(temp_path_for(path_)), mode_(mode) {
  register_temp_file(tmp_);
  if (mode_ == Mode::kPathOnly) return;
  out_.open(native_path(tmp_), std::ios::binary | std::ios::trunc);  // text too: "\n" on every OS, as on Linux
  if (!out_) {
    unregister_temp_file(tmp_);  // the destructor does not run for a throwing constructor
    fail(path_, "cannot open for writing");
  }
}

AtomicFile::~AtomicFile() {
  if (!committed_) {
    out_.close();
    std::error_code ec;
    std::filesystem::remove(native_path(tmp_), ec);
  }
  unregister_temp_file(tmp_);
}

void AtomicFile::commit() {
  bool ok = true;
  if (mode_ != Mode::kPathOnly) {
    out_.flush();
    ok = static_cast<bool>(out_);
    out_.close();
  }
  std::error_code ec;  // std::filesystem's rename replaces an existing file on Windows too
  if (ok) std::filesystem::rename(native_path(tmp_), native_path(path_), ec);
  if (!ok || ec) {
    std::filesystem::remove(native_path(tmp_), ec);
    committed_ = true;
    fail(path_, "write failed (disk full or not writable)");
  }
  committed_ = true;
}

std::string read_text_file(const std::string& path, size_t max_bytes) {
  std::ifstream in(native_path(path), std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open: " + std::strerror(errno));
  std::string s;
  char buf[4096];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    s.append(buf, static_cast<size_t>(in.gcount()));
    if (s.size() > max_bytes) throw std::runtime_error(path + ": larger than " + std::to_string(max_bytes) + " bytes");
  }
  if (in.bad()) throw std::runtime_error(path + ": read failed");
  return s;
}

}  // namespace speechface::io
