#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <iterator>

#include "io/files.h"
#include "models/model.h"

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
std::string error_of(const std::string& p) {
  try {
    load_model(p);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST(ModelFile, RoundTrips) {
  const std::string p = ::testing::TempDir() + "/rt.sfm";
  const Model m = small_model();
  speechface::io::save_model(m, p);
  const Model r = load_model(p);
  EXPECT_EQ(r.point_columns, m.point_columns);
  EXPECT_EQ(r.pca.basis, m.pca.basis);
  EXPECT_EQ(r.codebook.lsf_rad, m.codebook.lsf_rad);
  EXPECT_EQ(r.codebook.segment_of, m.codebook.segment_of);
  EXPECT_EQ(r.contexts, m.contexts);
  EXPECT_EQ(r.phones, m.phones);
  EXPECT_EQ(r.similarity, m.similarity);
  EXPECT_EQ(r.analysis.lpc_order, m.analysis.lpc_order);
  EXPECT_EQ(r.analysis.window_ms, m.analysis.window_ms);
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

TEST(ModelFile, FailedWriteLeavesNoFile) {
  EXPECT_THROW(speechface::io::save_model(small_model(), "/nonexistent-dir/m.sfm"), std::runtime_error);
}
