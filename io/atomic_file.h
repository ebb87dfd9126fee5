// speechface io: output written atomically (a file appears whole or not at all), the model file,
// and the small file helpers. Errors name the path.
#pragma once

#include <fstream>
#include <string>

#include "models/model.h"

namespace speechface::io {

// The one atomic-write helper: output goes to "<path>.tmp.<pid>" (registered for removal if a signal
// ends the process) and is renamed over path by commit(); removed if never committed. Bytes as given
// (no CRLF on Windows) in both kText and kBinary. kPathOnly: no
// stream is opened; another writer (libsndfile) writes temp_path() and closes it before commit().
class AtomicFile {
 public:
  enum class Mode { kText, kBinary, kPathOnly };
  explicit AtomicFile(std::string path, Mode mode = Mode::kText);  // throws naming the path
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;
  std::ostream& stream() { return out_; }
  const std::string& temp_path() const { return tmp_; }
  void commit();  // throws naming the path if the write or rename failed

 private:
  std::string path_, tmp_;
  std::ofstream out_;
  Mode mode_;
  bool committed_ = false;
};

// Atomic, checksummed model file (models::serialize_model). Throws naming the path.
void save_model(const models::Model& model, const std::string& path);

bool file_exists(const std::string& path);
// A small text file (config), at most max_bytes; throws naming the path.
std::string read_text_file(const std::string& path, size_t max_bytes = 1 << 20);

}  // namespace speechface::io
