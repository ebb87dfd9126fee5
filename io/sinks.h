// speechface io: where live face frames go. CSV (the same columns as `speechface synth`, then the
// controls), JSON lines, UDP datagrams (one JSON object each), OSC over UDP (liblo) and the VMC
// protocol (OSC blendshapes for avatar apps, liblo). Sinks run on the sink thread (or a pool
// worker), never on the audio or analysis thread.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "models/controls.h"

namespace speechface::io {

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
  // Output name of control c: the rename, else its ARKit / VRM1 name (set "vrm0": VRM0 names).
  std::string name(int c, const std::string& set = "") const;
};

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

struct SinkOptions {
  std::string vmc_names = "vrm0";  // vmc://: "vrm0" (A I U E O, the spec's default) | "vrm1" | "arkit"
};

// spec: "csv" | "jsonl" (stdout, or out_path if given) | "udp://host:port" | "osc://host:port" |
// "vmc://host[:port]" (port 39539, the avatar app's VMC receiver, when omitted). A file output is
// written atomically (temporary file renamed at finish()). Hosts are resolved here: an unresolvable
// one is an error naming it; an unreachable port is counted per datagram, never fatal.
std::unique_ptr<FrameSink> make_sink(const std::string& spec, const std::string& out_path, const SinkOptions& options = {});
inline constexpr int kVmcDefaultPort = 39539;

// Formatting shared with `synth` so that live and offline CSVs are byte-identical.
std::string format_number(double v, const char* fmt = "%.6g");
std::string csv_header(const std::vector<std::string>& point_columns, int n_pcs);
std::string csv_row(double time_s, const double* pcs, int n_pcs, const double* points, int n_dims);
// Control columns: ",bs_<name>" per blendshape then ",vis_<name>" per viseme (names as the layout's).
std::string csv_controls_header(const FrameLayout& layout);
std::string csv_controls(const FrameLayout& layout, const float* controls);
// The JSON object of one frame (the JSONL line without its newline; the WebSocket message).
std::string json_frame(const FaceFrame& frame, const FrameLayout& layout);

}  // namespace speechface::io
