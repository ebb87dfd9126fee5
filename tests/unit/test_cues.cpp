// Mouth cues (models/cues.h) and Rhubarb Lip Sync's formats (io/cue_text.h): the rule on hand-made
// controls, the cue builder's contiguity, cover and hold, and each format's exact text for a small
// cue list, as Rhubarb's own exporters lay it out.
#include <gtest/gtest.h>

#include <array>

#include "io/cue_text.h"
#include "models/controls.h"
#include "models/cues.h"

using namespace speechface;
using models::MouthCue;

namespace {
std::array<float, models::kNumControls> controls(float jaw, float close = 0, float pucker = 0, float funnel = 0) {
  std::array<float, models::kNumControls> c{};
  c[models::kJawOpen] = jaw;
  c[models::kMouthClose] = close;
  c[models::kMouthPucker] = pucker;
  c[models::kMouthFunnel] = funnel;
  return c;
}
}  // namespace

TEST(Cues, ShapeRule) {
  EXPECT_EQ(models::mouth_shape(controls(0.9f).data(), false), 'X');  // no speech: rest, however open
  EXPECT_EQ(models::mouth_shape(controls(0.1f).data(), true), 'A');
  EXPECT_EQ(models::mouth_shape(controls(0.5f, 0.6f).data(), true), 'A');  // lips pressed
  EXPECT_EQ(models::mouth_shape(controls(0.2f, 0, 0.5f).data(), true), 'F');
  EXPECT_EQ(models::mouth_shape(controls(0.5f, 0, 0.5f).data(), true), 'C');  // rounded but open: not puckered
  EXPECT_EQ(models::mouth_shape(controls(0.4f, 0, 0, 0.3f).data(), true), 'E');
  EXPECT_EQ(models::mouth_shape(controls(0.2f).data(), true), 'B');
  EXPECT_EQ(models::mouth_shape(controls(0.34f).data(), true), 'B');
  EXPECT_EQ(models::mouth_shape(controls(0.35f).data(), true), 'C');
  EXPECT_EQ(models::mouth_shape(controls(0.55f).data(), true), 'D');
  auto ou = controls(0.2f);
  ou[models::kVisemeOu] = 0.4f;
  EXPECT_EQ(models::mouth_shape(ou.data(), true), 'F');
}

TEST(Cues, ContiguousCoverAndHold) {
  // 60 Hz: X x10, B x1 (16.7 ms: shorter than a 24 fps frame), C x20, D x2, X x5
  std::vector<char> s(10, 'X');
  s.push_back('B');
  s.insert(s.end(), 20, 'C');
  s.insert(s.end(), 2, 'D');
  s.insert(s.end(), 5, 'X');
  const double dur = 38 / 60.0 + 0.004;
  const auto cues = models::mouth_cues(s, 60, dur, 24);
  ASSERT_FALSE(cues.empty());
  EXPECT_EQ(cues.front().start_s, 0.0);
  EXPECT_DOUBLE_EQ(cues.back().end_s, 0.64);  // the duration on the 10 ms grid
  for (size_t i = 0; i + 1 < cues.size(); ++i) {
    EXPECT_EQ(cues[i].end_s, cues[i + 1].start_s);
    EXPECT_NE(cues[i].shape, cues[i + 1].shape);
  }
  for (const auto& c : cues) EXPECT_GE(c.end_s - c.start_s, 1 / 24.0 - 0.01 - 1e-9) << c.shape;
  // the lone B frame joined the X before it; the two D frames (33 ms < 41.7 ms) joined C
  ASSERT_EQ(cues.size(), 3u);
  EXPECT_EQ(cues[0].shape, 'X');
  EXPECT_EQ(cues[1].shape, 'C');
  EXPECT_EQ(cues[2].shape, 'X');
  EXPECT_DOUBLE_EQ(cues[1].start_s, 0.18);  // frame 11 at 0.1833 s
  // at 60 fps every run holds a frame: nothing merged
  EXPECT_EQ(models::mouth_cues(s, 60, dur, 60).size(), 5u);
  EXPECT_THROW(models::mouth_cues(s, 60, dur, 0), std::invalid_argument);
  EXPECT_THROW(models::mouth_cues(s, 60, dur, 200), std::invalid_argument);
  EXPECT_THROW(models::mouth_cues(s, 60, 0, 24), std::invalid_argument);
  const auto none = models::mouth_cues({}, 60, 1.0, 24);  // no frames: one rest cue
  ASSERT_EQ(none.size(), 1u);
  EXPECT_EQ(none[0].shape, 'X');
  EXPECT_EQ(none[0].end_s, 1.0);
}

TEST(Cues, RhubarbFormats) {
  const std::vector<MouthCue> cues = {{0.0, 0.22, 'X'}, {0.22, 0.43, 'C'}, {0.43, 1.0, 'A'}, {1.0, 1.2, 'X'}};
  EXPECT_EQ(io::format_cues(cues, io::CueFormat::kTsv, "a.wav", 1.2), "0.00\tX\n0.22\tC\n0.43\tA\n1.00\tX\n1.20\tX\n");
  EXPECT_EQ(io::format_cues(cues, io::CueFormat::kJson, "/d/\"q\".wav", 1.2),
            "{\n  \"metadata\": {\n    \"soundFile\": \"/d/\\\"q\\\".wav\",\n    \"duration\": 1.20\n  },\n  \"mouthCues\": [\n"
            "    { \"start\": 0.00, \"end\": 0.22, \"value\": \"X\" },\n    { \"start\": 0.22, \"end\": 0.43, \"value\": \"C\" },\n"
            "    { \"start\": 0.43, \"end\": 1.00, \"value\": \"A\" },\n    { \"start\": 1.00, \"end\": 1.20, \"value\": \"X\" }\n  ]\n}\n");
  EXPECT_EQ(io::format_cues(cues, io::CueFormat::kXml, "a&b.wav", 1.2),
            "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<rhubarbResult>\n  <metadata>\n    <soundFile>a&amp;b.wav</soundFile>\n"
            "    <duration>1.20</duration>\n  </metadata>\n  <mouthCues>\n    <mouthCue start=\"0.00\" end=\"0.22\">X</mouthCue>\n"
            "    <mouthCue start=\"0.22\" end=\"0.43\">C</mouthCue>\n    <mouthCue start=\"0.43\" end=\"1.00\">A</mouthCue>\n"
            "    <mouthCue start=\"1.00\" end=\"1.20\">X</mouthCue>\n  </mouthCues>\n</rhubarbResult>\n");
  // .dat at 24 fps: frame 1 + floor(24 t); the end X on frame 29 (1 + 24 * 1.2 = 29.8)
  EXPECT_EQ(io::format_cues(cues, io::CueFormat::kDat, "a.wav", 1.2, 24), "MohoSwitch1\n1 X\n6 C\n11 A\n25 X\n29 X\n");
  EXPECT_EQ(io::format_cues(cues, io::CueFormat::kDat, "a.wav", 1.2, 24, true), "MohoSwitch1\n1 rest\n6 E\n11 MBP\n25 rest\n29 rest\n");
  EXPECT_THROW(io::format_cues(cues, io::CueFormat::kDat, "a.wav", 1.2, 12), std::invalid_argument);
  EXPECT_THROW(io::parse_cue_format("srt"), std::invalid_argument);
}
