// Model file: "SPFACEMD" magic, u32 format version, u64 payload bytes, payload, u32 CRC-32 (zlib)
// of the payload. Little-endian, fixed-width fields. Bytes only here: io::save_model writes them
// atomically; load_model reads a file (one read of its size, or a pipe to its end) or memory (the embedded built-in model).
#include <zlib.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string_view>

#include "model.h"

namespace speechface::models {
namespace {

constexpr char kMagic[8] = {'S', 'P', 'F', 'A', 'C', 'E', 'M', 'D'};

class Writer {
 public:
  template <typename T>
  void pod(const T& v) {
    const auto* p = reinterpret_cast<const char*>(&v);
    buf.insert(buf.end(), p, p + sizeof(T));
  }
  void str(const std::string& s) {
    pod<uint32_t>(static_cast<uint32_t>(s.size()));
    buf.insert(buf.end(), s.begin(), s.end());
  }
  template <typename T>
  void vec(const std::vector<T>& v) {
    pod<uint64_t>(v.size());
    const auto* p = reinterpret_cast<const char*>(v.data());
    buf.insert(buf.end(), p, p + v.size() * sizeof(T));
  }
  std::vector<char> buf;
};

class Reader {
 public:
  Reader(const char* data, size_t size, const std::string& path) : p_(data), end_(data + size), path_(path) {}
  template <typename T>
  T pod(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, p_, sizeof(T));
    p_ += sizeof(T);
    return v;
  }
  std::string str(const char* what) {
    const auto n = pod<uint32_t>(what);
    need(n, what);
    std::string s(p_, n);
    p_ += n;
    return s;
  }
  template <typename T>
  std::vector<T> vec(const char* what, uint64_t expected = UINT64_MAX) {
    const auto n = pod<uint64_t>(what);
    if (expected != UINT64_MAX && n != expected) fail(std::string(what) + " has " + std::to_string(n) +
                                                      " values, expected " + std::to_string(expected));
    if (n > static_cast<uint64_t>(end_ - p_) / sizeof(T)) fail(std::string("truncated in ") + what);
    std::vector<T> v(n);
    if (n) std::memcpy(v.data(), p_, n * sizeof(T));  // (memcpy from/to null is UB even for 0 bytes)
    p_ += n * sizeof(T);
    return v;
  }
  bool at_end() const { return p_ == end_; }
  [[noreturn]] void fail(const std::string& msg) const { throw std::runtime_error(path_ + ": model file " + msg); }

 private:
  void need(size_t n, const char* what) const {
    if (static_cast<size_t>(end_ - p_) < n) fail(std::string("truncated in ") + what);
  }
  const char* p_;
  const char* end_;
  std::string path_;
};

}  // namespace

std::string serialize_model(const Model& m) {
  Writer w;
  const auto& a = m.analysis;
  w.pod<int32_t>(a.sample_rate_hz);
  w.pod<double>(a.frame_rate_hz);
  w.pod<int32_t>(a.lpc_order);
  w.pod<double>(a.window_ms);
  w.pod<double>(a.preemphasis);
  w.pod<double>(a.lag_window_hz);
  w.pod<double>(a.white_noise_db);
  w.pod<double>(a.min_lsf_gap_rad);
  w.pod<uint32_t>(static_cast<uint32_t>(m.point_columns.size()));
  for (const auto& c : m.point_columns) w.str(c);
  w.pod<int32_t>(m.pca.n_dims);
  w.pod<int32_t>(m.pca.n_components);
  w.vec(m.pca.mean);
  w.vec(m.pca.basis);
  w.vec(m.pca.eigenvalues);
  w.pod<double>(m.pca.explained_variance);
  w.pod<int32_t>(m.codebook.lsf_order);
  w.pod<int32_t>(m.codebook.n_pcs);
  w.vec(m.codebook.lsf_rad);
  w.vec(m.codebook.pcs);
  w.vec(m.codebook.segment_of);
  w.pod<uint64_t>(m.contexts.size());
  for (const auto& c : m.contexts)
    for (int32_t id : c) w.pod<int32_t>(id);
  w.pod<uint32_t>(static_cast<uint32_t>(m.phones.size()));
  for (const auto& p : m.phones) w.str(p);
  w.vec(m.similarity);
  w.pod<double>(m.nu);
  w.str(m.info.normalisation);
  w.str(m.info.segmentation);
  w.pod<int64_t>(m.info.n_utterances);
  w.pod<int64_t>(m.info.n_frames);
  w.vec(m.codebook.energy);  // version 2: the energy term (empty: none)
  w.pod<double>(m.energy_ref_db);
  const auto& cb = m.codebook;  // version 3: the k-d order (the layout's, when built)
  w.vec(cb.has_search_layout() ? std::vector<int32_t>(cb.search_order.begin(), cb.search_order.begin() + cb.n_codewords())
                               : cb.kd_order());
  w.vec(cb.lsf_weight);  // version 4: Eq. 5's a_k (empty: none) and their beta (-1: none)
  w.pod<double>(cb.fitted_energy_weight);

  const uint32_t crc = static_cast<uint32_t>(
      crc32(0L, reinterpret_cast<const Bytef*>(w.buf.data()), static_cast<uInt>(w.buf.size())));
  const uint32_t version = Model::kVersion;
  const uint64_t size = w.buf.size();
  std::string out(kMagic, sizeof kMagic);
  out.append(reinterpret_cast<const char*>(&version), sizeof version);
  out.append(reinterpret_cast<const char*>(&size), sizeof size);
  out.append(w.buf.data(), w.buf.size());
  out.append(reinterpret_cast<const char*>(&crc), sizeof crc);
  return out;
}

std::string model_note(const Model& m, const std::string& name) {
  if (m.codebook.has_energy()) return "";
  return "model " + name + " (format version " + std::to_string(m.file_version) +
         ") has no codeword energies: it runs without Eq. 5's energy term (retrain it to use the term)";
}

Model load_model(const std::string& path) {
  namespace fs = std::filesystem;
  // path is UTF-8 (the C API's and the CLI's); as a char8_t path it reaches Windows as a wide one.
  const fs::path p(std::u8string_view(reinterpret_cast<const char8_t*>(path.data()), path.size()));
  std::error_code ec;
  const auto status = fs::status(p, ec);
  if (fs::is_directory(status)) throw std::runtime_error(path + ": is a directory, not a model file");
  errno = 0;
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open model file (" + std::strerror(errno ? errno : ENOENT) + ")");
  // A file: its size in one read (a file that shrinks meanwhile reads short, and parse names it). A
  // pipe: to the end, 64 KiB at a time.
  const bool regular = fs::is_regular_file(status);
  const auto size = regular ? fs::file_size(p, ec) : std::uintmax_t{0};
  std::string bytes(regular && !ec ? static_cast<size_t>(size) : size_t{1} << 16, '\0');
  size_t got = 0;
  for (;;) {
    if (got == bytes.size()) {
      if (regular) break;
      bytes.resize(2 * bytes.size());
    }
    in.read(bytes.data() + got, static_cast<std::streamsize>(bytes.size() - got));
    got += static_cast<size_t>(in.gcount());
    if (in.bad()) throw std::runtime_error(path + ": read failed");
    if (in.eof()) break;
  }
  return parse_model(bytes.data(), got, path);
}

Model parse_model(const char* data, size_t n_bytes, const std::string& path) {
  const std::string_view bytes(data, n_bytes);
  Reader header(bytes.data(), bytes.size(), path);
  if (bytes.size() < sizeof kMagic || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    header.fail("has no speechface magic number (not a model file)");
  for (size_t i = 0; i < sizeof kMagic; ++i) header.pod<char>("magic");
  const auto version = header.pod<uint32_t>("version");
  if (version < 1 || version > Model::kVersion)
    header.fail("version " + std::to_string(version) + ", this build reads versions 1 to " +
                std::to_string(Model::kVersion) + " (retrain the model)");
  const auto size = header.pod<uint64_t>("header");
  const size_t header_bytes = sizeof kMagic + 4 + 8;
  if (bytes.size() < header_bytes + 4 || size != bytes.size() - header_bytes - 4)
    header.fail("truncated: header promises " + std::to_string(size) + " payload bytes, file has " +
                std::to_string(bytes.size() >= header_bytes + 4 ? bytes.size() - header_bytes - 4 : 0));
  const char* payload = bytes.data() + header_bytes;
  uint32_t stored_crc;
  std::memcpy(&stored_crc, payload + size, 4);
  const uint32_t crc = static_cast<uint32_t>(crc32(0L, reinterpret_cast<const Bytef*>(payload), static_cast<uInt>(size)));
  if (crc != stored_crc) header.fail("checksum mismatch (corrupted file)");

  Reader r(payload, size, path);
  Model m;
  auto& a = m.analysis;
  a.sample_rate_hz = r.pod<int32_t>("analysis");
  a.frame_rate_hz = r.pod<double>("analysis");
  a.lpc_order = r.pod<int32_t>("analysis");
  a.window_ms = r.pod<double>("analysis");
  a.preemphasis = r.pod<double>("analysis");
  a.lag_window_hz = r.pod<double>("analysis");
  a.white_noise_db = r.pod<double>("analysis");
  a.min_lsf_gap_rad = r.pod<double>("analysis");
  if (a.lpc_order < 1 || a.lpc_order > dsp::kMaxLpcOrder) r.fail("has an invalid lpc order");
  const auto n_cols = r.pod<uint32_t>("point names");
  for (uint32_t i = 0; i < n_cols; ++i) m.point_columns.push_back(r.str("point names"));
  m.pca.n_dims = r.pod<int32_t>("pca");
  m.pca.n_components = r.pod<int32_t>("pca");
  if (m.pca.n_dims != static_cast<int>(n_cols) || m.pca.n_components < 1 || m.pca.n_components > m.pca.n_dims)
    r.fail("has inconsistent PCA dimensions");
  m.pca.mean = r.vec<double>("pca mean", m.pca.n_dims);
  m.pca.basis = r.vec<double>("pca basis", static_cast<uint64_t>(m.pca.n_dims) * m.pca.n_components);
  m.pca.eigenvalues = r.vec<double>("pca eigenvalues", m.pca.n_components);
  m.pca.explained_variance = r.pod<double>("pca");
  m.codebook.lsf_order = r.pod<int32_t>("codebook");
  m.codebook.n_pcs = r.pod<int32_t>("codebook");
  if (m.codebook.lsf_order != a.lpc_order || m.codebook.n_pcs != m.pca.n_components)
    r.fail("codebook dimensions do not match its analysis settings");
  m.codebook.lsf_rad = r.vec<float>("codebook lsf");
  const uint64_t n_cw = m.codebook.lsf_rad.size() / a.lpc_order;
  if (n_cw == 0 || m.codebook.lsf_rad.size() % a.lpc_order) r.fail("codebook is empty or ragged");
  m.codebook.pcs = r.vec<float>("codebook pcs", n_cw * m.codebook.n_pcs);
  m.codebook.segment_of = r.vec<int32_t>("codebook segments", n_cw);
  const auto n_ctx = r.pod<uint64_t>("contexts");
  if (n_ctx > size / sizeof(ContextPhone)) r.fail("truncated in contexts");
  m.contexts.resize(n_ctx);
  for (auto& c : m.contexts)
    for (auto& id : c) id = r.pod<int32_t>("contexts");
  const auto n_phones = r.pod<uint32_t>("phones");
  for (uint32_t i = 0; i < n_phones; ++i) m.phones.push_back(r.str("phones"));
  m.similarity = r.vec<double>("similarity", static_cast<uint64_t>(n_phones) * n_phones);
  m.nu = r.pod<double>("nu");
  m.info.normalisation = r.str("train info");
  m.info.segmentation = r.str("train info");
  m.info.n_utterances = r.pod<int64_t>("train info");
  m.info.n_frames = r.pod<int64_t>("train info");
  m.file_version = version;
  if (version >= 2) {
    m.codebook.energy = r.vec<float>("codebook energy");
    if (!m.codebook.energy.empty() && m.codebook.energy.size() != n_cw) r.fail("has codebook energies for the wrong number of codewords");
    m.energy_ref_db = r.pod<double>("energy reference");
    for (float v : m.codebook.energy)
      if (!std::isfinite(v)) r.fail("has a non-finite codeword energy");
    if (!std::isfinite(m.energy_ref_db)) r.fail("has a non-finite energy reference");
  }
  std::vector<int32_t> kd_order;
  if (version >= 3) kd_order = r.vec<int32_t>("codebook search order", n_cw);
  if (version >= 4) {
    m.codebook.lsf_weight = r.vec<float>("Eq. 5 weights");
    m.codebook.fitted_energy_weight = r.pod<double>("Eq. 5 weights");
    if (!m.codebook.lsf_weight.empty() && m.codebook.lsf_weight.size() != static_cast<size_t>(a.lpc_order))
      r.fail("has " + std::to_string(m.codebook.lsf_weight.size()) + " Eq. 5 weights for " + std::to_string(a.lpc_order) + " LSFs");
    for (float v : m.codebook.lsf_weight)
      if (!(v > 0.0f && v <= 1000.0f)) r.fail("has an Eq. 5 weight outside (0, 1000]");
    const double beta = m.codebook.fitted_energy_weight;
    if (!(beta == -1.0 || (beta >= 0.0 && beta <= 100.0))) r.fail("has a fitted energy weight outside [0, 100] (or -1: none)");
  }
  if (!r.at_end()) r.fail("has trailing bytes after the payload");
  for (float v : m.codebook.lsf_rad)
    if (!(v > 0.0f && v < 3.1416f)) r.fail("has a codeword LSF outside (0, pi)");
  for (float v : m.codebook.pcs)
    if (!std::isfinite(v)) r.fail("has a non-finite codeword PC");
  for (const auto* vec : {&m.pca.mean, &m.pca.basis, &m.pca.eigenvalues})
    for (double v : *vec)
      if (!std::isfinite(v)) r.fail("has a non-finite PCA value");
  for (int32_t s : m.codebook.segment_of)
    if (s < 0 || (!m.contexts.empty() && s >= static_cast<int32_t>(m.contexts.size()))) r.fail("has a bad segment index");
  for (const auto& c : m.contexts)
    for (int32_t id : c)
      if (id < kNoPhone || id >= static_cast<int32_t>(n_phones)) r.fail("has a bad phone index");
  if (version < 3) {
    m.codebook.build_search_layout();
  } else {
    try {
      m.codebook.build_search_layout(kd_order);
    } catch (const std::invalid_argument& e) {
      r.fail(std::string("has a bad search order (") + e.what() + ")");
    }
  }
  return m;
}

}  // namespace speechface::models
