// speechface io: a frame's text forms, the bytes every writer shares (the CSV and JSONL sinks, `synth`,
// the server's WebSocket messages), so that live and offline CSVs are byte-identical.
// fmt: a printf format for one double ("%.<p>f" and "%.<p>g" take a fast path with the same output);
// non-finite values print "nan". append_*: onto s, for writers that reuse one buffer.
#pragma once

#include <string>
#include <vector>

#include "engine/frame.h"

namespace speechface::io {

std::string format_number(double v, const char* fmt = "%.6g");
void append_number(std::string& s, double v, const char* fmt = "%.6g");
void append_csv_row(std::string& s, double time_s, const double* pcs, int n_pcs, const double* points, int n_dims);
std::string csv_header(const std::vector<std::string>& point_columns, int n_pcs);
std::string csv_row(double time_s, const double* pcs, int n_pcs, const double* points, int n_dims);
// Control columns: ",bs_<name>" per blendshape then ",vis_<name>" per viseme (names as the layout's).
std::string csv_controls_header(const engine::FrameLayout& layout);
std::string csv_controls(const engine::FrameLayout& layout, const float* controls);
// The JSON object of one frame (the JSONL line without its newline; the WebSocket message).
std::string json_frame(const engine::FaceFrame& frame, const engine::FrameLayout& layout);

}  // namespace speechface::io
