// serve's binary frames (io/frame_binary.h) in C++, against the layout docs/PROTOCOL.md writes down,
// read back here byte by byte at its documented offsets (not through the writer's own code): the
// header, each record's fixed fields, its arrays in the hello's order, NaN aperture, the flags, and
// a layout without controls.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>

#include "engine/frame.h"
#include "io/frame_binary.h"
#include "models/model.h"

using namespace speechface;

namespace {
template <class T>
T at(const std::string& s, size_t off) {
  EXPECT_LE(off + sizeof(T), s.size()) << "read past the message at " << off;
  T v{};
  if (off + sizeof(T) <= s.size()) std::memcpy(&v, s.data() + off, sizeof(T));
  return v;
}

engine::FaceFrame frame_of(const models::Model& m, int64_t i, bool speech, double aperture_mm) {
  engine::FaceFrame f;
  f.index = i;
  f.pose_time_s = i / 60.0;
  f.capture_time_s = 10.0 + i;
  f.pose_capture_time_s = 9.0 + i;
  f.emit_time_s = 11.0 + i;
  f.speech = speech;
  f.energy_db = -30.5;
  f.aperture_mm = aperture_mm;
  f.n_pcs = m.pca.n_components;
  f.n_dims = m.pca.n_dims;
  for (int k = 0; k < f.n_pcs; ++k) f.pcs[k] = 0.5 * k + i;
  for (int d = 0; d < f.n_dims; ++d) f.points[d] = -1.0 * d - i;
  f.has_controls = true;
  for (int c = 0; c < models::kNumControls; ++c) f.controls[c] = 0.05f * static_cast<float>(c);
  return f;
}
}  // namespace

TEST(FrameBinary, RecordsSitWhereTheProtocolSays) {
  const auto& m = models::builtin_model();
  const auto cal = models::calibrate_controls(m);
  const auto layout = engine::make_frame_layout(m.point_columns, m.pca.n_components, cal, {});
  ASSERT_TRUE(layout.controls);
  const size_t n_pcs = static_cast<size_t>(m.pca.n_components), n_points = m.point_columns.size();
  const size_t n_bs = layout.blendshapes.size(), n_vis = layout.visemes.size();
  const size_t record = 60 + 4 * (n_pcs + n_points + n_bs + n_vis);
  EXPECT_EQ(io::binary_record_bytes(layout), record);

  std::string msg;
  io::begin_binary_frames(msg, layout);
  ASSERT_EQ(msg.size(), 8u);
  EXPECT_EQ(std::string(msg.data(), 4), "SFF1");
  EXPECT_EQ(at<uint16_t>(msg, 4), 0);
  const auto f0 = frame_of(m, 7, true, 3.25), f1 = frame_of(m, 8, false, std::nan(""));
  io::append_binary_frame(msg, f0, layout);
  io::append_binary_frame(msg, f1, layout);
  ASSERT_EQ(msg.size(), 8 + 2 * record);
  EXPECT_EQ(at<uint16_t>(msg, 4), 2) << "n_frames";
  EXPECT_EQ(at<uint16_t>(msg, 6), record) << "record_bytes";
  EXPECT_EQ(io::binary_frame_count(msg), 2);

  for (int r = 0; r < 2; ++r) {
    const auto& f = r == 0 ? f0 : f1;
    const size_t o = 8 + static_cast<size_t>(r) * record;
    EXPECT_EQ(at<int64_t>(msg, o), f.index);
    EXPECT_EQ(at<double>(msg, o + 8), f.pose_time_s);
    EXPECT_EQ(at<double>(msg, o + 16), f.capture_time_s);
    EXPECT_EQ(at<double>(msg, o + 24), f.pose_capture_time_s);
    EXPECT_EQ(at<double>(msg, o + 32), f.emit_time_s);
    EXPECT_EQ(at<float>(msg, o + 40), static_cast<float>(f.energy_db));
    if (r == 0) EXPECT_EQ(at<float>(msg, o + 44), 3.25f);
    else EXPECT_TRUE(std::isnan(at<float>(msg, o + 44))) << "a missing aperture is NaN (JSON's null)";
    EXPECT_EQ(at<uint8_t>(msg, o + 48), r == 0 ? 3 : 2) << "flags: 1 speech, 2 controls";
    EXPECT_EQ(at<uint8_t>(msg, o + 49), 0);
    EXPECT_EQ(at<uint16_t>(msg, o + 50), n_pcs);
    EXPECT_EQ(at<uint16_t>(msg, o + 52), n_points);
    EXPECT_EQ(at<uint16_t>(msg, o + 54), n_bs);
    EXPECT_EQ(at<uint16_t>(msg, o + 56), n_vis);
    EXPECT_EQ(at<uint16_t>(msg, o + 58), 0);
    size_t p = o + 60;
    for (size_t k = 0; k < n_pcs; ++k, p += 4) EXPECT_EQ(at<float>(msg, p), static_cast<float>(f.pcs[k])) << "pc " << k;
    for (size_t d = 0; d < n_points; ++d, p += 4) EXPECT_EQ(at<float>(msg, p), static_cast<float>(f.points[d])) << "point " << d;
    for (int c : layout.blendshapes) {
      EXPECT_EQ(at<float>(msg, p), f.controls[c]) << "blendshape " << c;
      p += 4;
    }
    for (int c : layout.visemes) {
      EXPECT_EQ(at<float>(msg, p), f.controls[c]) << "viseme " << c;
      p += 4;
    }
    EXPECT_EQ(p, o + record);
  }
}

TEST(FrameBinary, ControlsOffLeaveTheArraysOut) {
  const auto& m = models::builtin_model();
  models::ControlsConfig off;
  off.enabled = false;
  const auto layout = engine::make_frame_layout(m.point_columns, m.pca.n_components, models::calibrate_controls(m), off);
  ASSERT_FALSE(layout.controls);
  const size_t record = 60 + 4 * (static_cast<size_t>(m.pca.n_components) + m.point_columns.size());
  EXPECT_EQ(io::binary_record_bytes(layout), record);
  std::string msg;
  io::begin_binary_frames(msg, layout);
  io::append_binary_frame(msg, frame_of(m, 0, true, 1.0), layout);
  ASSERT_EQ(msg.size(), 8 + record);
  EXPECT_EQ(at<uint8_t>(msg, 8 + 48), 1) << "speech, no controls";
  EXPECT_EQ(at<uint16_t>(msg, 8 + 54), 0);
  EXPECT_EQ(at<uint16_t>(msg, 8 + 56), 0);
}
