// Trajectory CSV parser + 60 Hz resampling: values finite where valid, errors name the file.
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "fuzz_common.h"
#include "io/files.h"
#include "models/trajectory.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto& path = fuzz::write_input(data, size, ".csv");
  speechface::models::RawTrajectory raw;
  try {
    raw = speechface::io::read_trajectory_csv(path);
  } catch (const std::exception& e) {
    FUZZ_CHECK(std::string(e.what()).find(path) != std::string::npos);
    return 0;
  }
  std::vector<int> cols(raw.columns.size());
  std::iota(cols.begin(), cols.end(), 0);
  const double dur = speechface::models::trajectory_duration_s(raw);
  const int64_t n_frames = std::isfinite(dur) && dur > 0 && dur < 600 ? static_cast<int64_t>(dur * 60) + 1 : 10;
  try {
    const auto t = speechface::models::resample_trajectory(raw, cols, n_frames, {});
    for (int64_t f = 0; f < t.n_frames; ++f)
      if (t.valid[f])
        for (size_t d = 0; d < cols.size(); ++d) FUZZ_CHECK(std::isfinite(t.values[f * cols.size() + d]));
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
  return 0;
}
