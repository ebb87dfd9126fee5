// speechface io: a corpus's files (corpus_file.h): trajectory CSVs, label files, manifests.
#include "corpus_file.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>

#include "atomic_file.h"
#include "platform.h"

namespace speechface::io {
namespace {

[[noreturn]] void fail(const std::string& where, const std::string& what) { throw std::runtime_error(where + ": " + what); }

using platform::native_path;

std::string dirname_of(const std::string& path) {
  const std::u8string d = native_path(path).parent_path().u8string();
  return d.empty() ? "." : std::string(d.begin(), d.end());
}

std::string resolve(const std::string& base_dir, const std::string& p) {
  if (p.empty() || p[0] == '/' || native_path(p).is_absolute()) return p;
  return base_dir + "/" + p;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  for (char c : s) {
    if (c == sep) {
      out.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  out.push_back(cur);
  return out;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

// Strict number parse: the whole field must be a finite number (or empty / nan -> NaN, *missing).
bool parse_number(const std::string& field, double* v, bool* missing) {
  const std::string f = trim(field);
  *missing = false;
  if (f.empty() || f == "nan" || f == "NaN" || f == "NAN") {
    *missing = true;
    *v = std::numeric_limits<double>::quiet_NaN();
    return true;
  }
  char* end = nullptr;
  errno = 0;
  *v = std::strtod(f.c_str(), &end);
  return end && *end == '\0' && errno == 0 && std::isfinite(*v);
}

}  // namespace

models::RawTrajectory read_trajectory_csv(const std::string& path) {
  std::ifstream in(native_path(path));
  if (!in) fail(path, "trajectory file not found or unreadable");
  std::string line;
  if (!std::getline(in, line)) fail(path, "trajectory file is empty: expected a header 'time_s,<POINT>_<axis>,...'");
  auto header = split(line, ',');
  for (auto& h : header) h = trim(h);
  if (header.empty() || header[0] != "time_s")
    fail(path + ":1", "first column is '" + header[0] + "', expected 'time_s'");
  if (header.size() < 2) fail(path + ":1", "no point columns after time_s");
  models::RawTrajectory raw;
  raw.columns.assign(header.begin() + 1, header.end());
  for (size_t c = 0; c < raw.columns.size(); ++c) {
    if (raw.columns[c].empty()) fail(path + ":1", "column " + std::to_string(c + 2) + " has no name");
    for (size_t d = 0; d < c; ++d)
      if (raw.columns[d] == raw.columns[c]) fail(path + ":1", "column '" + raw.columns[c] + "' appears twice");
  }
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    const auto fields = split(line, ',');
    if (fields.size() != header.size())
      fail(path + ":" + std::to_string(line_no),
           "has " + std::to_string(fields.size()) + " fields, expected " + std::to_string(header.size()) + " as in the header");
    double t;
    bool missing;
    if (!parse_number(fields[0], &t, &missing) || missing)
      fail(path + ":" + std::to_string(line_no), "time_s '" + trim(fields[0]) + "' is not a number");
    if (!raw.time_s.empty() && !(t > raw.time_s.back()))
      fail(path + ":" + std::to_string(line_no), "time_s " + trim(fields[0]) + " is not after the previous row's");
    raw.time_s.push_back(t);
    for (size_t c = 1; c < fields.size(); ++c) {
      double v;
      if (!parse_number(fields[c], &v, &missing))
        fail(path + ":" + std::to_string(line_no),
             "column '" + header[c] + "': expected a number or an empty field, got '" + trim(fields[c]) + "'");
      raw.values.push_back(v);
    }
  }
  if (raw.time_s.size() < 2) fail(path, "trajectory has fewer than 2 rows");
  // Point trackers run at 100-1000 Hz; a mean row rate far above that is a broken time column.
  const double rate_hz = static_cast<double>(raw.time_s.size() - 1) / (raw.time_s.back() - raw.time_s.front());
  if (!(rate_hz <= kMaxTrajectoryRateHz))
    fail(path, "time_s gives a mean rate of " + std::to_string(rate_hz) + " rows per second, above the " +
                   std::to_string(static_cast<int>(kMaxTrajectoryRateHz)) + " Hz limit: is time_s in seconds?");
  return raw;
}

models::Labels read_labels(const std::string& path) {
  std::ifstream in(native_path(path));
  if (!in) fail(path, "label file not found or unreadable");
  models::Labels labels;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    std::istringstream ss(line);
    std::string a, b, lab, extra;
    ss >> a >> b >> lab;
    const std::string where = path + ":" + std::to_string(line_no);
    double s, e;
    bool missing;
    if (lab.empty()) fail(where, "expected 'start_s end_s label'");
    if (!parse_number(a, &s, &missing) || missing || !parse_number(b, &e, &missing) || missing)
      fail(where, "start/end '" + a + " " + b + "' are not numbers (expected seconds)");
    if (s < 0 || !(e > s)) fail(where, "expected 0 <= start < end, got " + a + " " + b);
    if (!labels.end_s.empty() && s < labels.end_s.back() - 1e-6)
      fail(where, "label starts at " + a + " s, before the previous one ends");
    std::getline(ss, extra);
    labels.start_s.push_back(s);
    labels.end_s.push_back(e);
    labels.phone.push_back(lab);
  }
  if (labels.empty()) fail(path, "label file has no labels");
  return labels;
}

std::vector<ManifestRow> read_manifest(const std::string& path, bool need_trajectory) {
  std::ifstream in(native_path(path));
  if (!in) fail(path, "manifest not found or unreadable");
  std::string line;
  if (!std::getline(in, line)) fail(path, "manifest is empty: expected a header 'utt<TAB>audio<TAB>trajectory<TAB>labels'");
  auto header = split(line, '\t');
  for (auto& h : header) h = trim(h);
  auto col = [&](const std::string& name) -> int {
    for (size_t i = 0; i < header.size(); ++i) if (header[i] == name) return static_cast<int>(i);
    return -1;
  };
  const int c_utt = col("utt"), c_audio = col("audio"), c_traj = col("trajectory"), c_lab = col("labels");
  if (c_utt < 0 || c_audio < 0 || (need_trajectory && c_traj < 0))
    fail(path + ":1", need_trajectory ? "header must have tab-separated columns utt, audio, trajectory (and labels)"
                                      : "header must have tab-separated columns utt, audio (and trajectory, labels)");
  const std::string base = dirname_of(path);
  std::vector<ManifestRow> rows;
  int line_no = 1;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) continue;
    auto f = split(line, '\t');
    const std::string where = path + ":" + std::to_string(line_no);
    const int need = std::max({c_utt, c_audio, need_trajectory ? c_traj : 0}) + 1;
    if (static_cast<int>(f.size()) < need)
      fail(where, "has " + std::to_string(f.size()) + " tab-separated fields, expected at least " + std::to_string(need));
    ManifestRow r;
    r.manifest = path;
    r.line = line_no;
    r.utt = trim(f[c_utt]);
    r.audio = resolve(base, trim(f[c_audio]));
    if (c_traj >= 0 && c_traj < static_cast<int>(f.size()) && !trim(f[c_traj]).empty()) r.trajectory = resolve(base, trim(f[c_traj]));
    if (c_lab >= 0 && c_lab < static_cast<int>(f.size()) && !trim(f[c_lab]).empty()) r.labels = resolve(base, trim(f[c_lab]));
    if (r.utt.empty() || trim(f[c_audio]).empty() || (need_trajectory && r.trajectory.empty()))
      fail(where, need_trajectory ? "empty utt, audio or trajectory field" : "empty utt or audio field");
    if (r.utt.find('/') != std::string::npos || r.utt == "." || r.utt == "..") fail(where, "utt '" + r.utt + "' is not a plain name");
    for (const auto* p : {&r.audio, &r.trajectory, &r.labels})
      if (!p->empty() && !file_exists(*p)) fail(where, "points to '" + *p + "', which does not exist");
    rows.push_back(r);
  }
  if (rows.empty()) fail(path, "manifest lists no utterances");
  return rows;
}

}  // namespace speechface::io
