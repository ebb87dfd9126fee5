#pragma once
#include <gtest/gtest.h>

#include <cstdlib>
#include <string>
#include <vector>

#include "io/corpus.h"
#include "io/files.h"

inline std::string data_dir() {
  const char* env = std::getenv("SPEECHFACE_DATA");
  return env ? env : SPEECHFACE_DATA_DIR;
}

// A part the test needs is missing: skipped on a developer's machine, a failure under CI=true
// (CI must run every test; only skips listed by design, such as allocation counting under
// sanitizers, are allowed there).
#define SKIP_OR_FAIL(message)                                              \
  do {                                                                     \
    if (std::getenv("CI")) FAIL() << message << " (CI=true: required)";    \
    else GTEST_SKIP() << message;                                          \
  } while (0)

#define REQUIRE_DATA(rel)                                                                       \
  if (!speechface::io::file_exists(data_dir() + "/" + (rel)))                                   \
  SKIP_OR_FAIL("shared data not found at " << data_dir() << "/" << (rel)                       \
               << " (set SPEECHFACE_DATA to ../shared/data)")

// Line by line: a's line, then b's line without its first field (time_s), e.g. synth --out joined
// with synth --controls-out = the live CSV.
inline std::string join_csv_columns(const std::string& a, const std::string& b) {
  std::string out;
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    const size_t ie = a.find('\n', i), je = b.find('\n', j);
    const std::string la = a.substr(i, ie - i), lb = b.substr(j, je - j);
    const size_t comma = lb.find(',');
    out += la + (comma == std::string::npos ? "" : lb.substr(comma)) + "\n";
    if (ie == std::string::npos || je == std::string::npos) break;
    i = ie + 1;
    j = je + 1;
  }
  return out;
}

inline speechface::models::Model train_on(const std::vector<std::string>& manifests,
                                          speechface::models::TrainConfig tc = {}) {
  using namespace speechface;
  std::vector<std::string> paths;
  for (const auto& m : manifests) paths.push_back(data_dir() + "/" + m);
  const auto rows = io::read_manifests(paths);
  const auto cols = io::common_columns(rows);
  io::CorpusConfig cc;
  std::vector<models::TrainUtterance> corpus;
  for (const auto& r : rows) corpus.push_back(io::load_utterance(r, cols, cc));
  return models::train(corpus, cols, cc.analysis, tc);
}
