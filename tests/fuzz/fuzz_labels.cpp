// Phone label parser: intervals finite and ordered, or an error naming the file.
#include <cmath>
#include <stdexcept>

#include "fuzz_common.h"
#include "io/files.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& path = fuzz::write_input(data, size, ".lab");
  try {
    const auto l = speechface::io::read_labels(path);
    FUZZ_CHECK(l.start_s.size() == l.end_s.size() && l.start_s.size() == l.phone.size());
    for (size_t i = 0; i < l.start_s.size(); ++i) {
      FUZZ_CHECK(std::isfinite(l.start_s[i]) && std::isfinite(l.end_s[i]));
      FUZZ_CHECK(l.end_s[i] >= l.start_s[i]);
    }
  } catch (const std::exception& e) {
    FUZZ_CHECK(std::string(e.what()).find(path) != std::string::npos);
  }
  return 0;
}
