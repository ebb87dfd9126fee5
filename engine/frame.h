// speechface engine: the 60 Hz face frame, what a stream's frames hold (FrameLayout) and the sink
// interface the edge implements. The frame's text forms (CSV, JSON) are the edge's: io/frame_text.h.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "models/controls.h"

namespace speechface::engine {

inline constexpr int kMaxFramePcs = 64;
inline constexpr int kMaxFrameDims = 192;

// One 60 Hz pose. Fixed size: lives in a lock-free queue without allocation.
struct FaceFrame {
  int64_t index = 0;            // pose index n
  double pose_time_s = 0;       // n / 60: the time of the pose this frame describes
  double capture_time_s = 0;    // steady clock when the newest audio sample it used was captured
  double pose_capture_time_s = 0;  // steady clock when the audio at the pose's own time was captured
  double emit_time_s = 0;       // steady clock when the sink took it
  double ready_time_s = 0;      // steady clock when the audio block that completed the frame arrived
  bool speech = false;          // frame energy above the speech threshold
  double energy_db = 0;
  double aperture_mm = 0;       // UL - LL on the vertical axis (NaN if the model lacks them)
  int n_pcs = 0, n_dims = 0;
  double pcs[kMaxFramePcs];
  double points[kMaxFrameDims];
  bool has_controls = false;
  float controls[models::kNumControls];  // in [0, 1], indexed by models::Control
};

// What the frames of a stream hold, given to the sink before the first frame.
struct FrameLayout {
  std::vector<std::string> point_columns;
  int n_pcs = 0;
  bool controls = false;           // frames carry controls
  std::vector<int> blendshapes;    // supported ARKit controls (models::Control), in order
  std::vector<int> visemes;        // supported visemes
  std::array<std::string, models::kNumControls> rename;  // a rig's own names ("" = standard)
  std::string name_set;            // the visemes' names in JSON: "" (VRM1) | "vrm0"
  // Output name of control c: the rename, else its ARKit / VRM1 name (set "vrm0": VRM0 names).
  std::string name(int c, const std::string& set = "") const;
  std::string_view name_view(int c, const std::string& set = "") const;  // the same, without a copy
};

// Implemented at the edge (io: CSV, JSONL, UDP, OSC, VMC; the server). Called from one thread: a
// LiveSession's sink thread, or a thread running many streams in turn (then write() must not block).
class FrameSink {
 public:
  virtual ~FrameSink() = default;
  virtual void begin(const FrameLayout& layout) = 0;
  // Returns false when the sink can no longer take frames (closed pipe, ...); error() says why.
  virtual bool write(const FaceFrame& frame) = 0;
  virtual bool finish() = 0;  // flush / commit; false on failure
  virtual std::string error() const = 0;
  virtual std::string description() const = 0;
};

// The layout of a stream's frames: the model's points and PCs, and the supported controls.
FrameLayout make_frame_layout(const std::vector<std::string>& point_columns, int n_pcs,
                              const models::ControlCalibration& calibration, const models::ControlsConfig& controls);

}  // namespace speechface::engine
