#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <thread>
#include <fstream>
#include <iterator>

#include <zlib.h>

#include "io/files.h"
#include "models/model.h"
#include "models/weighter.h"

using namespace speechface::models;

namespace {
Model small_model() {
  Model m;
  m.point_columns = {"UL_x", "UL_z"};
  m.pca.n_dims = 2;
  m.pca.n_components = 1;
  m.pca.mean = {1.0, 2.0};
  m.pca.basis = {0.6, 0.8};
  m.pca.eigenvalues = {3.0};
  m.pca.explained_variance = 0.99;
  m.codebook.lsf_order = m.analysis.lpc_order;
  m.codebook.n_pcs = 1;
  for (int i = 0; i < 10; ++i) {
    for (int k = 0; k < m.analysis.lpc_order; ++k) m.codebook.lsf_rad.push_back(0.1f * (k + 1));
    m.codebook.pcs.push_back(static_cast<float>(i));
    m.codebook.segment_of.push_back(i / 5);
  }
  m.phones = {"a", "b"};
  m.similarity = {1.0, 0.5, 0.5, 1.0};
  m.contexts = {ContextPhone{-1, -1, -1, 0, 1, -1, -1}, ContextPhone{-1, -1, 0, 1, -1, -1, -1}};
  m.info.normalisation = "utterance";
  m.info.segmentation = "labels";
  for (int i = 0; i < 10; ++i) m.codebook.energy.push_back(-0.3f * static_cast<float>(i));
  m.energy_ref_db = -21.5;
  m.codebook.build_search_layout();
  return m;
}

std::vector<char> slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void spit(const std::string& p, const std::vector<char>& b) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(b.data(), static_cast<std::streamsize>(b.size()));
}
// A model file of `version` around `payload` (magic, version, size, payload, CRC-32).
std::string wrap(const std::string& payload, uint32_t version) {
  const uint32_t crc = static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(payload.data()), static_cast<uInt>(payload.size())));
  const uint64_t size = payload.size();
  std::string f = "SPFACEMD";
  f.append(reinterpret_cast<const char*>(&version), 4);
  f.append(reinterpret_cast<const char*>(&size), 8);
  f += payload;
  f.append(reinterpret_cast<const char*>(&crc), 4);
  return f;
}
constexpr size_t kHeaderBytes = 8 + 4 + 8;
constexpr size_t kV4TailBytes = 8 + 8;  // version 4's fields without weights: an empty vector's count, beta -1
std::string payload_of(const std::string& file) { return file.substr(kHeaderBytes, file.size() - kHeaderBytes - 4); }
std::string error_of(const std::string& p) {
  try {
    load_model(p);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}
}  // namespace

// Every field, with every analysis setting away from its default (a field the writer forgets, or
// the reader takes from the defaults, fails here).
TEST(ModelFile, RoundTrips) {
  const std::string p = ::testing::TempDir() + "/rt.sfm";
  Model m = small_model();
  auto& a = m.analysis;
  a.sample_rate_hz = 16000;  // the analysis rate stays the engine's; the rest move
  a.frame_rate_hz = 50.0;
  a.window_ms = 27.5;
  a.preemphasis = 0.93;
  a.lag_window_hz = 45.0;
  a.white_noise_db = -37.0;
  a.min_lsf_gap_rad = 0.0041;
  m.nu = 8.5;
  m.info.n_utterances = 17;
  m.info.n_frames = 12345;
  for (int k = 0; k < a.lpc_order; ++k) m.codebook.lsf_weight.push_back(0.25f + 0.5f * static_cast<float>(k));
  m.codebook.fitted_energy_weight = 0.4;
  speechface::io::save_model(m, p);
  const Model r = load_model(p);
  EXPECT_EQ(r.analysis.sample_rate_hz, a.sample_rate_hz);
  EXPECT_EQ(r.analysis.frame_rate_hz, a.frame_rate_hz);
  EXPECT_EQ(r.analysis.lpc_order, a.lpc_order);
  EXPECT_EQ(r.analysis.window_ms, a.window_ms);
  EXPECT_EQ(r.analysis.preemphasis, a.preemphasis);
  EXPECT_EQ(r.analysis.lag_window_hz, a.lag_window_hz);
  EXPECT_EQ(r.analysis.white_noise_db, a.white_noise_db);
  EXPECT_EQ(r.analysis.min_lsf_gap_rad, a.min_lsf_gap_rad);
  EXPECT_EQ(r.point_columns, m.point_columns);
  EXPECT_EQ(r.pca.n_dims, m.pca.n_dims);
  EXPECT_EQ(r.pca.n_components, m.pca.n_components);
  EXPECT_EQ(r.pca.mean, m.pca.mean);
  EXPECT_EQ(r.pca.basis, m.pca.basis);
  EXPECT_EQ(r.pca.eigenvalues, m.pca.eigenvalues);
  EXPECT_EQ(r.pca.explained_variance, m.pca.explained_variance);
  EXPECT_EQ(r.codebook.lsf_order, m.codebook.lsf_order);
  EXPECT_EQ(r.codebook.n_pcs, m.codebook.n_pcs);
  EXPECT_EQ(r.codebook.lsf_rad, m.codebook.lsf_rad);
  EXPECT_EQ(r.codebook.pcs, m.codebook.pcs);
  EXPECT_EQ(r.codebook.segment_of, m.codebook.segment_of);
  EXPECT_TRUE(r.codebook.has_search_layout()) << "the derived search layout is built at load";
  EXPECT_EQ(r.contexts, m.contexts);
  EXPECT_EQ(r.phones, m.phones);
  EXPECT_EQ(r.similarity, m.similarity);
  EXPECT_EQ(r.nu, m.nu);
  EXPECT_EQ(r.info.normalisation, m.info.normalisation);
  EXPECT_EQ(r.info.segmentation, m.info.segmentation);
  EXPECT_EQ(r.info.n_utterances, m.info.n_utterances);
  EXPECT_EQ(r.info.n_frames, m.info.n_frames);
  EXPECT_EQ(r.codebook.energy, m.codebook.energy);
  EXPECT_EQ(r.energy_ref_db, m.energy_ref_db);
  EXPECT_EQ(r.codebook.lsf_weight, m.codebook.lsf_weight);
  EXPECT_EQ(r.codebook.fitted_energy_weight, 0.4);
  EXPECT_EQ(r.file_version, Model::kVersion);
  EXPECT_EQ(r.codebook.search_dims(), m.analysis.lpc_order + 1);
  EXPECT_EQ(r.codebook.search_order, m.codebook.search_order) << "the stored k-d order";
  EXPECT_EQ(speechface::models::serialize_model(r), speechface::models::serialize_model(m)) << "byte-identical when saved again";
}

// A version 1 file (before the energy term): it loads, without codeword energies, and says so.
TEST(ModelFile, Version1LoadsWithoutTheEnergyTerm) {
  Model m = small_model();
  m.codebook.energy.clear();
  m.energy_ref_db = 0.0;
  // Version 1 = version 4 without its Eq. 5 weights, the k-d order (its u64 count and the 10
  // indices), energy vector (its u64 count, 0 here) and E_ref double.
  std::string payload = payload_of(speechface::models::serialize_model(m));
  payload.resize(payload.size() - kV4TailBytes - (8 + 10 * 4) - 16);
  const std::string v1 = wrap(payload, 1);
  const Model r = speechface::models::parse_model(v1.data(), v1.size(), "old.sfm");
  EXPECT_EQ(r.file_version, 1u);
  EXPECT_FALSE(r.codebook.has_energy());
  EXPECT_EQ(r.codebook.lsf_rad, m.codebook.lsf_rad);
  EXPECT_NE(speechface::models::model_note(r, "old.sfm").find("without Eq. 5's energy term"), std::string::npos);
  EXPECT_EQ(speechface::models::model_note(small_model(), "new.sfm"), "");
}

// A version 2 file (before the stored k-d order): it loads, computing the order, and gives the
// same layout as version 3 (which loads the order it stored).
TEST(ModelFile, Version2ComputesTheSearchOrder) {
  const Model m = small_model();
  const std::string v4 = speechface::models::serialize_model(m);
  std::string payload = payload_of(v4);
  payload.resize(payload.size() - kV4TailBytes - (8 + 10 * 4));
  const std::string v2 = wrap(payload, 2);
  const Model r2 = speechface::models::parse_model(v2.data(), v2.size(), "v2.sfm");
  EXPECT_EQ(r2.file_version, 2u);
  EXPECT_TRUE(r2.codebook.has_search_layout());
  EXPECT_EQ(r2.codebook.search_order, m.codebook.search_order);
  EXPECT_EQ(r2.codebook.lsf_blocked, m.codebook.lsf_blocked);
  EXPECT_EQ(speechface::models::serialize_model(r2), v4) << "saved again: version 4, the order it computed";
}

// A version 3 file (before Eq. 5's weights, as the built-in models are): a = 1 and the caller's beta.
TEST(ModelFile, Version3LoadsWithoutEq5Weights) {
  Model m = small_model();
  std::string payload = payload_of(speechface::models::serialize_model(m));
  payload.resize(payload.size() - kV4TailBytes);
  const std::string v3 = wrap(payload, 3);
  const Model r = speechface::models::parse_model(v3.data(), v3.size(), "v3.sfm");
  EXPECT_EQ(r.file_version, 3u);
  EXPECT_FALSE(r.codebook.has_lsf_weights());
  EXPECT_EQ(r.codebook.fitted_energy_weight, -1.0);
  EXPECT_EQ(speechface::models::effective_config(r.codebook, {}).energy_weight, WeighterConfig{}.energy_weight);
  EXPECT_EQ(speechface::models::model_note(r, "v3.sfm"), "");
}

// Eq. 5 weights that cannot be (a count other than the LSFs', zero, negative, NaN, a beta out of
// range), behind a valid checksum: a clear error naming the file and the field.
TEST(ModelFile, BadEq5WeightsAreNamed) {
  auto file_with = [](std::vector<float> a, double beta) {
    Model m = small_model();
    m.codebook.lsf_weight = std::move(a);
    m.codebook.fitted_energy_weight = beta;
    return speechface::models::serialize_model(m);
  };
  const int P = small_model().analysis.lpc_order;
  const std::vector<std::pair<std::string, std::string>> cases = {
      {file_with(std::vector<float>(3, 1.0f), 0.4), "Eq. 5 weights for"},
      {file_with(std::vector<float>(P, 0.0f), 0.4), "Eq. 5 weight outside"},
      {file_with(std::vector<float>(P, -1.0f), 0.4), "Eq. 5 weight outside"},
      {file_with(std::vector<float>(P, std::nanf("")), 0.4), "Eq. 5 weight outside"},
      {file_with(std::vector<float>(P, 1.0f), 1e9), "fitted energy weight outside"},
      {file_with(std::vector<float>(P, 1.0f), std::nan("")), "fitted energy weight outside"}};
  for (const auto& [bytes, want] : cases) {
    try {
      speechface::models::parse_model(bytes.data(), bytes.size(), "w.sfm");
      ADD_FAILURE() << "loaded, expected '" << want << "'";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("w.sfm: model file has"), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(want), std::string::npos) << e.what();
    }
  }
}

// A stored order that is not a permutation of the codewords (out of range either way, or a
// duplicate), behind a valid checksum: a clear error naming it, not a layout that lost a codeword.
TEST(ModelFile, ABadSearchOrderIsNamed) {
  const std::string payload = payload_of(speechface::models::serialize_model(small_model()));
  const size_t order_at = payload.size() - kV4TailBytes - 10 * 4;  // the 10 indices, then version 4's fields
  int32_t second;
  std::memcpy(&second, payload.data() + order_at + 4, 4);
  for (const int32_t bad : {-1, 10, second}) {
    std::string p = payload;
    std::memcpy(p.data() + order_at, &bad, 4);
    const std::string f = wrap(p, Model::kVersion);
    try {
      speechface::models::parse_model(f.data(), f.size(), "bad.sfm");
      ADD_FAILURE() << "a bad search order loaded (first entry " << bad << ")";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("bad.sfm: model file has a bad search order"), std::string::npos) << e.what();
    }
  }
}

TEST(ModelFile, EveryTruncationIsAClearError) {
  const std::string p = ::testing::TempDir() + "/trunc.sfm";
  speechface::io::save_model(small_model(), p);
  const auto bytes = slurp(p);
  for (size_t n = 0; n < bytes.size(); n += 7) {
    spit(p, std::vector<char>(bytes.begin(), bytes.begin() + static_cast<long>(n)));
    const auto e = error_of(p);
    ASSERT_FALSE(e.empty()) << "truncated to " << n << " bytes loaded";
    EXPECT_NE(e.find(p), std::string::npos) << e;
  }
}

TEST(ModelFile, EveryFlippedByteIsDetected) {
  const std::string p = ::testing::TempDir() + "/flip.sfm";
  speechface::io::save_model(small_model(), p);
  const auto bytes = slurp(p);
  for (size_t i = 0; i < bytes.size(); ++i) {
    auto b = bytes;
    b[i] ^= 0x10;
    spit(p, b);
    EXPECT_FALSE(error_of(p).empty()) << "flip at byte " << i << " went unnoticed";
  }
}

TEST(ModelFile, WrongVersionAndWrongFileAreNamed) {
  const std::string p = ::testing::TempDir() + "/ver.sfm";
  speechface::io::save_model(small_model(), p);
  auto b = slurp(p);
  b[8] = 99;  // version field follows the 8-byte magic
  spit(p, b);
  EXPECT_NE(error_of(p).find("version 99"), std::string::npos) << error_of(p);
  spit(p, std::vector<char>{'R', 'I', 'F', 'F', 0, 0, 0, 0, 'W', 'A', 'V', 'E'});
  EXPECT_NE(error_of(p).find("magic"), std::string::npos);
  EXPECT_NE(error_of("/nonexistent/x.sfm").find("cannot open"), std::string::npos);
}

// A model read from a pipe (a shell's <(...)) is the file's model; a directory is named as one.
TEST(ModelFile, PipeLoadsTheSameModelAndADirectoryIsNamed) {
#ifndef _WIN32  // a POSIX FIFO: Windows' named pipes are not files in a folder
  const std::string fifo = ::testing::TempDir() + "/model.fifo";
  const std::string serialized = serialize_model(speechface::models::builtin_model());
  const std::vector<char> bytes(serialized.begin(), serialized.end());
  ASSERT_GT(bytes.size(), size_t{1} << 17);  // more than the pipe reader's first 64 KiB buffer, twice
  std::remove(fifo.c_str());
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::thread writer([&] { spit(fifo, bytes); });
  const Model from_pipe = load_model(fifo);
  writer.join();
  std::remove(fifo.c_str());
  EXPECT_EQ(serialize_model(from_pipe), serialized);
#endif
  EXPECT_NE(error_of(::testing::TempDir()).find("is a directory"), std::string::npos) << error_of(::testing::TempDir());
}

TEST(ModelFile, FailedWriteLeavesNoFile) {
  EXPECT_THROW(speechface::io::save_model(small_model(), "/nonexistent-dir/m.sfm"), std::runtime_error);
}
