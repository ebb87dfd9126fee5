// speechface io: a corpus's files: trajectory CSVs, label files, manifests. Every error is a
// std::runtime_error whose message names the file (and line/column) and what was expected.
#pragma once

#include <string>
#include <vector>

#include "models/labels.h"
#include "models/trajectory.h"

namespace speechface::io {

// Header "time_s,<POINT>_<axis>,..."; an empty field (or nan) = not tracked. time_s strictly increasing,
// mean row rate at most kMaxTrajectoryRateHz.
inline constexpr double kMaxTrajectoryRateHz = 10000.0;
models::RawTrajectory read_trajectory_csv(const std::string& path);

// "start_s end_s label" per line, seconds, ascending, start < end.
models::Labels read_labels(const std::string& path);

struct ManifestRow {
  std::string utt, audio, trajectory, labels;  // paths resolved against the manifest's folder
  std::string manifest;
  int line = 0;
};
// Tab-separated, header "utt audio trajectory labels" (labels column may be empty or absent).
// need_trajectory = false (batch synthesis): the trajectory column may be absent or empty.
std::vector<ManifestRow> read_manifest(const std::string& path, bool need_trajectory = true);

}  // namespace speechface::io
