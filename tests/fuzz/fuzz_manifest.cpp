// Manifest TSV parser: any bytes give rows or a std::exception naming the file; nothing else.
#include <stdexcept>

#include "fuzz_common.h"
#include "io/files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& path = fuzz::write_input(data, size, ".tsv");
  try {
    const auto rows = speechface::io::read_manifest(path);
    for (const auto& r : rows) FUZZ_CHECK(!r.audio.empty() && !r.trajectory.empty());
  } catch (const std::exception& e) {
    FUZZ_CHECK(std::string(e.what()).find(path) != std::string::npos);  // errors name the file
  }
  return 0;
}
