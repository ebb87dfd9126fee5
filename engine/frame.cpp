#include "frame.h"

#include <cmath>
#include <charconv>
#include <cstdio>
#include <cstring>

namespace speechface::engine {

void append_number(std::string& s, double v, const char* fmt) {
  if (!std::isfinite(v)) {
    s += "nan";
    return;
  }
  char buf[64];
  // "%.<p>f" and "%.<p>g" by std::to_chars (specified as printf's output for the same precision, and
  // several times faster); anything else by snprintf.
  const size_t len = std::strlen(fmt);
  if (len >= 4 && len <= 5 && fmt[0] == '%' && fmt[1] == '.' && (fmt[len - 1] == 'f' || fmt[len - 1] == 'g')) {
    int precision = 0;
    bool digits = true;
    for (size_t i = 2; i + 1 < len; ++i) {
      digits = digits && fmt[i] >= '0' && fmt[i] <= '9';
      precision = precision * 10 + (fmt[i] - '0');
    }
    if (digits) {
      const auto r = std::to_chars(buf, buf + sizeof buf, v,
                                   fmt[len - 1] == 'f' ? std::chars_format::fixed : std::chars_format::general, precision);
      if (r.ec == std::errc()) {
        s.append(buf, r.ptr);
        return;
      }
    }
  }
  std::snprintf(buf, sizeof buf, fmt, v);
  s += buf;
}

std::string format_number(double v, const char* fmt) {
  std::string s;
  append_number(s, v, fmt);
  return s;
}

std::string csv_header(const std::vector<std::string>& cols, int n_pcs) {
  std::string s = "time_s";
  for (int k = 0; k < n_pcs; ++k) s += ",pc" + std::to_string(k + 1);
  for (const auto& c : cols) s += "," + c;
  return s + "\n";
}

void append_csv_row(std::string& s, double time_s, const double* pcs, int n_pcs, const double* points, int n_dims) {
  append_number(s, time_s, "%.6f");
  for (int k = 0; k < n_pcs; ++k) {
    s += ',';
    append_number(s, pcs[k], "%.6g");
  }
  for (int d = 0; d < n_dims; ++d) {
    s += ',';
    append_number(s, points[d], "%.4f");
  }
  s += '\n';
}

std::string csv_row(double time_s, const double* pcs, int n_pcs, const double* points, int n_dims) {
  std::string s;
  append_csv_row(s, time_s, pcs, n_pcs, points, n_dims);
  return s;
}

std::string FrameLayout::name(int c, const std::string& set) const {
  if (c < 0 || c >= models::kNumControls) return "";
  if (!rename[c].empty()) return rename[c];
  if (models::is_viseme(c)) return set == "vrm0" ? models::vrm0_name(c) : models::vrm1_name(c);
  return models::arkit_name(c);
}

std::string csv_controls_header(const FrameLayout& layout) {
  std::string s;
  if (!layout.controls) return s;
  for (int c : layout.blendshapes) s += ",bs_" + layout.name(c);
  for (int c : layout.visemes) s += ",vis_" + layout.name(c);
  return s;
}

std::string csv_controls(const FrameLayout& layout, const float* v) {
  std::string s;
  if (!layout.controls) return s;
  for (int c : layout.blendshapes) s += "," + format_number(v[c], "%.4f");
  for (int c : layout.visemes) s += "," + format_number(v[c], "%.4f");
  return s;
}

namespace {
// JSON string body for names (ours are plain; a rig's rename may hold anything).
std::string json_escape(const std::string& in) {
  std::string s;
  for (char ch : in) {
    const unsigned char u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') s += '\\', s += ch;
    else if (u < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", u);
      s += b;
    } else s += ch;
  }
  return s;
}
}  // namespace

std::string json_frame(const FaceFrame& f, const FrameLayout& layout) {
  const auto& cols = layout.point_columns;
  std::string s = "{\"frame\":" + std::to_string(f.index) + ",\"pose_time_s\":" + format_number(f.pose_time_s, "%.6f") +
                  ",\"capture_time_s\":" + format_number(f.capture_time_s, "%.6f") +
                  ",\"pose_capture_time_s\":" + format_number(f.pose_capture_time_s, "%.6f") +
                  ",\"emit_time_s\":" + format_number(f.emit_time_s, "%.6f") + ",\"speech\":" + (f.speech ? "true" : "false") +
                  ",\"energy_db\":" + format_number(f.energy_db, "%.2f");
  s += ",\"aperture_mm\":" + (std::isfinite(f.aperture_mm) ? format_number(f.aperture_mm, "%.4f") : std::string("null"));
  s += ",\"pcs\":[";
  for (int k = 0; k < f.n_pcs; ++k) s += (k ? "," : "") + format_number(f.pcs[k]);
  s += "],\"points\":{";
  for (int d = 0; d < f.n_dims; ++d) s += (d ? ",\"" : "\"") + cols[d] + "\":" + format_number(f.points[d], "%.4f");
  s += "}";
  if (layout.controls && f.has_controls) {
    auto group = [&](const char* key, const std::vector<int>& ids) {
      s += std::string(",\"") + key + "\":{";
      for (size_t i = 0; i < ids.size(); ++i)
        s += (i ? ",\"" : "\"") + json_escape(layout.name(ids[i], layout.name_set)) + "\":" + format_number(f.controls[ids[i]], "%.4f");
      s += "}";
    };
    group("blendshapes", layout.blendshapes);
    group("visemes", layout.visemes);
  }
  return s + "}";
}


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
