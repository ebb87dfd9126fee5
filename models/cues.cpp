#include "cues.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "controls.h"

namespace speechface::models {

char mouth_shape(const float* c, bool speech) {
  if (!speech) return 'X';
  const float jaw = c[kJawOpen];
  if (jaw < 0.15f || c[kMouthClose] >= 0.5f) return 'A';
  if (std::max(c[kMouthPucker], c[kVisemeOu]) >= 0.35f && jaw < 0.35f) return 'F';
  if (std::max(c[kMouthFunnel], c[kVisemeOh]) >= 0.3f) return 'E';
  if (jaw < 0.35f) return 'B';
  if (jaw < 0.55f) return 'C';
  return 'D';
}

std::vector<MouthCue> mouth_cues(const std::vector<char>& shapes, double frame_rate_hz, double duration_s, double hold_fps) {
  if (!(hold_fps > 0 && hold_fps <= 100)) throw std::invalid_argument("cues: --fps must be in (0, 100] (cues are on a 10 ms grid)");
  if (!(duration_s > 0) || !std::isfinite(duration_s)) throw std::invalid_argument("cues: the audio has no duration");
  if (!(frame_rate_hz > 0)) throw std::invalid_argument("cues: frame rate must be positive");
  std::vector<MouthCue> runs;  // equal shapes merged
  for (size_t n = 0; n < shapes.size(); ++n) {
    const double t = std::min(duration_s, static_cast<double>(n) / frame_rate_hz);
    if (t >= duration_s) break;
    if (runs.empty() || runs.back().shape != shapes[n]) runs.push_back({t, t, shapes[n]});
  }
  if (runs.empty()) runs.push_back({0, 0, 'X'});
  runs.front().start_s = 0;
  for (size_t i = 0; i + 1 < runs.size(); ++i) runs[i].end_s = runs[i + 1].start_s;
  runs.back().end_s = duration_s;
  // Hold: a run shorter than one animation frame joins the cue before it (the first, the one after).
  const double min_s = 1.0 / hold_fps;
  for (bool changed = true; changed && runs.size() > 1;) {
    changed = false;
    for (size_t i = 0; i < runs.size() && runs.size() > 1; ++i) {
      if (runs[i].end_s - runs[i].start_s >= min_s - 1e-9) continue;
      if (i == 0) {
        runs[1].start_s = runs[0].start_s;
      } else {
        runs[i - 1].end_s = runs[i].end_s;
      }
      runs.erase(runs.begin() + static_cast<std::ptrdiff_t>(i));
      changed = true;
      break;
    }
    // neighbours that now share a shape become one cue
    for (size_t i = 0; i + 1 < runs.size();) {
      if (runs[i].shape == runs[i + 1].shape) {
        runs[i].end_s = runs[i + 1].end_s;
        runs.erase(runs.begin() + static_cast<std::ptrdiff_t>(i) + 1);
      } else {
        ++i;
      }
    }
  }
  // Rhubarb's 10 ms grid; the ends stay the next starts.
  for (auto& r : runs) r.start_s = std::round(r.start_s * 100.0) / 100.0;
  for (size_t i = 0; i + 1 < runs.size(); ++i) runs[i].end_s = runs[i + 1].start_s;
  runs.back().end_s = std::round(duration_s * 100.0) / 100.0;
  return runs;
}

}  // namespace speechface::models
