// libFuzzer helpers: the parsers take paths, so each input is written to one reused file in /dev/shm.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace fuzz {
inline const std::string& input_path(const char* ext) {
  static const std::string p = "/dev/shm/speechface-fuzz-" + std::to_string(getpid()) + ext;
  return p;
}
inline const std::string& write_input(const uint8_t* data, size_t size, const char* ext) {
  const std::string& p = input_path(ext);
  FILE* f = std::fopen(p.c_str(), "wb");
  if (!f) std::abort();
  if (size) std::fwrite(data, 1, size, f);
  std::fclose(f);
  return p;
}
// A finding, not an expected error: abort so libFuzzer keeps the input.
#define FUZZ_CHECK(cond)                                                        \
  do {                                                                          \
    if (!(cond)) {                                                              \
      std::fprintf(stderr, "FUZZ_CHECK failed: %s (%s:%d)\n", #cond, __FILE__, __LINE__); \
      std::abort();                                                             \
    }                                                                           \
  } while (0)
}  // namespace fuzz
