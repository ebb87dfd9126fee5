// speechface models: avatar face controls from a synthesized pose. ARKit mouth blendshapes and VRM
// visemes, derived from articulatory measures of the frame's points (lip aperture, mouth width,
// protrusion, lip heights), each mapped to [0, 1] by a per-model calibration computed from the
// codebook alone (no extra data; works for every model file version).
//
// Pure functions and one small per-stream state (optional smoothing): ControlMapper::map() is
// real-time safe after prepare() (noexcept, no allocation, no locks).
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "model.h"

namespace speechface::models {

// Every control the engine can drive, in a fixed order (the index into FaceFrame::controls).
enum Control : int {
  kJawOpen, kMouthClose, kMouthFunnel, kMouthPucker,
  kMouthStretchLeft, kMouthStretchRight, kMouthSmileLeft, kMouthSmileRight,
  kMouthLowerDownLeft, kMouthLowerDownRight, kMouthUpperUpLeft, kMouthUpperUpRight,
  kVisemeAa, kVisemeIh, kVisemeOu, kVisemeEe, kVisemeOh,
  kNumControls
};
inline constexpr int kFirstViseme = kVisemeAa;
// ARKit spelling (Apple), VRM 1.0 and VRM 0.x preset names; "" where a set has no such control.
const char* arkit_name(int control);     // "jawOpen" ... (visemes: "")
const char* vrm1_name(int control);      // "aa" "ih" "ou" "ee" "oh" (blendshapes: "")
const char* vrm0_name(int control);      // "A" "I" "U" "E" "O"
inline bool is_viseme(int control) { return control >= kFirstViseme && control < kNumControls; }

// Articulatory measures of one pose, in the model's own axes and units (mm). NaN where the model's
// points cannot support a measure.
enum Measure : int { kAperture, kWidth, kProtrusion, kUpperLip, kLowerLip, kCornerLeft, kCornerRight, kNumMeasures };
const char* measure_name(int measure);  // "aperture" ...

// Columns the measures read, resolved from the model's point names. Vertical axis: z when the
// lower lip has one, else y (2-D sets); anterior: x; lateral (3-D only): y.
struct MeasurePoints {
  int ul_v = -1, ll_v = -1;           // UL/LL vertical
  int ul_a = -1, ll_a = -1;           // UL/LL anterior (protrusion)
  int ul_lat = -1, ll_lat = -1;       // UL/LL lateral (midline for the corners)
  std::array<int, 3> lc{-1, -1, -1}, rc{-1, -1, -1};  // corner coordinates (x, y, z or x, y)
  int corner_dims = 0;
  bool has(int measure) const;
};
int point_column(const std::vector<std::string>& columns, const std::string& name);  // -1 if absent
std::string vertical_axis(const std::vector<std::string>& columns, const std::string& lower = "LL");
// The single lip-column resolver (live, eval, demo, controls): `lower`/`upper` are point names
// (default LL/UL), `axis` "" = z when the lower lip has one, else y. -1 for a column the model lacks.
struct LipColumns {
  int lower = -1, upper = -1;
  std::string lower_name, upper_name;  // e.g. "LL_z"
  bool found() const { return lower >= 0 && upper >= 0; }
};
LipColumns lip_columns(const std::vector<std::string>& columns, const std::string& lower = "LL",
                       const std::string& upper = "UL", const std::string& axis = "");
MeasurePoints resolve_measure_points(const std::vector<std::string>& columns, const std::string& lower = "LL",
                                     const std::string& upper = "UL");

// points[n_dims] -> measures[kNumMeasures] (NaN where unsupported). noexcept, no allocation.
void compute_measures(const MeasurePoints& mp, const double* points, double* measures) noexcept;

// Per measure: rest (the pose the model synthesizes for silence: the weighted codewords nearest a
// silent frame, i.e. near its non-speech training frames; for the aperture, lips together: the 20th
// percentile of the codewords, measured on the dev sets), lo / hi (5th / 95th percentiles over every
// codeword's pose: what the speaker did). Weights also fade to 0 below the speech threshold.
struct ControlCalibration {
  MeasurePoints points;
  std::array<double, kNumMeasures> rest{}, lo{}, hi{};
  std::array<bool, kNumMeasures> supported{};
  std::array<bool, kNumControls> control_supported{};
};
// From the codebook alone (any model file version); a few ms for 20k codewords.
ControlCalibration calibrate_controls(const Model& model, const std::string& lower = "LL", const std::string& upper = "UL");
std::string describe_support(const ControlCalibration& c);  // "measures: aperture, ...; controls: ..."

// User tuning, per control: gain (value * gain, clipped to [0, 1]), smoothing (one-pole low-pass,
// time constant in ms; 0 = none; adds about that much lag), output name (a rig's own morph name).
struct ControlsConfig {
  bool enabled = true;
  std::array<double, kNumControls> gain;
  std::array<double, kNumControls> smoothing_ms{};
  std::array<std::string, kNumControls> rename;  // "" = the standard name of the set in use
  double gate_below_db = 10.0;  // speech gate: weights fade to 0 from threshold to threshold - this
  ControlsConfig() { gain.fill(1.0); }
};
// Parses {"gain": {"jawOpen": 1.4}, "smoothing_ms": {"jawOpen": 30}, "rename": {"jawOpen": "JawOpen"}}
// (keys: ARKit, VRM1 or VRM0 names; unknown keys and values outside gain [0, 10], smoothing [0, 1000]
// ms are errors naming the file and key). Throws std::runtime_error.
ControlsConfig parse_controls_config(const std::string& json_text, const std::string& source);

class ControlMapper {
 public:
  void prepare(const ControlCalibration& calibration, const ControlsConfig& config, double frame_rate_hz,
               double speech_threshold_db);
  // Real-time safe. points[n_dims], frame energy (dBFS) -> out[kNumControls] in [0, 1] (0 where a
  // control is unsupported). Finite for any input (NaN points or energy give neutral weights).
  void map(const double* points, double energy_db, float* out) noexcept;
  void reset() noexcept { state_.fill(0.0); }
  const ControlCalibration& calibration() const { return cal_; }

 private:
  ControlCalibration cal_;
  ControlsConfig cfg_;
  std::array<double, kNumControls> alpha_{}, state_{};
  double gate_hi_db_ = -45.0;
};

// Offline: controls for every frame (n_frames x kNumControls), rows aligned with points/energy.
std::vector<float> compute_controls(const ControlCalibration& calibration, const ControlsConfig& config,
                                    double frame_rate_hz, double speech_threshold_db, const double* points,
                                    int n_dims, const double* energy_db, int64_t n_frames);

}  // namespace speechface::models
