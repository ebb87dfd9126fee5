#pragma once
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "engine/corpus.h"
#include "io/files.h"

inline std::string data_dir() {
  const char* env = std::getenv("SPEECHFACE_DATA");
  return env ? env : SPEECHFACE_DATA_DIR;
}

#define REQUIRE_DATA(rel)                                                                       \
  if (!speechface::io::file_exists(data_dir() + "/" + (rel)))                                   \
  GTEST_SKIP() << "shared data not found at " << data_dir() << "/" << (rel)                    \
               << " (set SPEECHFACE_DATA to ../shared/data)"

inline speechface::models::Model train_on(const std::vector<std::string>& manifests,
                                          speechface::models::TrainConfig tc = {}) {
  using namespace speechface;
  std::vector<std::string> paths;
  for (const auto& m : manifests) paths.push_back(data_dir() + "/" + m);
  const auto rows = engine::read_manifests(paths);
  const auto cols = engine::common_columns(rows);
  engine::CorpusConfig cc;
  std::vector<models::TrainUtterance> corpus;
  for (const auto& r : rows) corpus.push_back(engine::load_utterance(r, cols, cc));
  return models::train(corpus, cols, cc.analysis, tc);
}
