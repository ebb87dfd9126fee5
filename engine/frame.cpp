#include "frame.h"

namespace speechface::engine {

std::string_view FrameLayout::name_view(int c, const std::string& set) const {
  if (c < 0 || c >= models::kNumControls) return {};
  if (!rename[c].empty()) return rename[c];
  if (models::is_viseme(c)) return set == "vrm0" ? models::vrm0_name(c) : models::vrm1_name(c);
  return models::arkit_name(c);
}

std::string FrameLayout::name(int c, const std::string& set) const { return std::string(name_view(c, set)); }

FrameLayout make_frame_layout(const std::vector<std::string>& point_columns, int n_pcs,
                              const models::ControlCalibration& calibration, const models::ControlsConfig& controls) {
  FrameLayout l;
  l.point_columns = point_columns;
  l.n_pcs = n_pcs;
  l.controls = controls.enabled;
  for (int c = 0; c < models::kNumControls; ++c)
    if (calibration.control_supported[c]) (models::is_viseme(c) ? l.visemes : l.blendshapes).push_back(c);
  l.rename = controls.rename;
  return l;
}

}  // namespace speechface::engine
