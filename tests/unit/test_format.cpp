// The CSV's number formatting (exact integer digits, else std::to_chars) against snprintf, the reference:
// live and offline CSVs must stay byte-identical to what they were.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "engine/frame.h"
#include "io/frame_text.h"

using namespace speechface;

TEST(Format, AppendNumberEqualsSnprintf) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> mant(-1.0, 1.0);
  std::uniform_int_distribution<int> exp10(-12, 8);
  std::vector<double> values = {0.0, -0.0, 0.5, -0.5, 1e-5, -1e-5, 0.00005, 0.000049999, 1.0, 123456.5, 1e21, -1e-300,
                                5e-324, 0.1 + 0.2, 2.5, 3.5, -2.5, 0.125, 9.99995, 99999.95};
  for (int i = 0; i < 20000; ++i) values.push_back(mant(rng) * std::pow(10.0, exp10(rng)));
  // The integer-digit fast path's hard cases: values a hair from half-way between two outputs (at 2-12
  // decimals, and at %g's 6 significant digits), powers of ten and their neighbours, and the range
  // a CSV holds (PCs, millimetres).
  std::uniform_int_distribution<int64_t> n(-2000000, 2000000);
  for (int i = 0; i < 20000; ++i) {
    const double scale = std::pow(10.0, 2 + i % 11);
    const double half = (static_cast<double>(n(rng)) + 0.5) / scale;
    values.insert(values.end(), {half, std::nextafter(half, 0.0), std::nextafter(half, 1e300)});
  }
  for (int e = -6; e <= 10; ++e) {
    const double p10 = std::pow(10.0, e);
    for (double v : {p10, std::nextafter(p10, 0.0), std::nextafter(p10, 1e300), p10 * (1 - 5e-7), p10 * (1 + 5e-7)})
      values.insert(values.end(), {v, -v});
  }
  std::uniform_real_distribution<double> csv(-200.0, 200.0);
  for (int i = 0; i < 20000; ++i) values.push_back(csv(rng));
  int compared = 0;
  for (const char* fmt : {"%.6g", "%.4f", "%.6f", "%.2f", "%.3g", "%.10g", "%.0f", "%.12f"}) {
    for (double v : values) {
      char want[512];
      std::snprintf(want, sizeof want, fmt, v);
      std::string got;
      io::append_number(got, v, fmt);
      ASSERT_EQ(got, want) << fmt << " of " << v;
      ++compared;
    }
  }
  EXPECT_EQ(io::format_number(NAN, "%.4f"), "nan");
  EXPECT_EQ(io::format_number(INFINITY), "nan");
  EXPECT_EQ(io::format_number(1.5, "%8.3f"), "   1.500");  // not the fast path: snprintf
  char huge[512];
  std::snprintf(huge, sizeof huge, "%.4f", -1e300);
  EXPECT_EQ(io::format_number(-1e300, "%.4f"), huge);  // 306 characters: whole, not cut
  EXPECT_GT(compared, 100000);
}

// A CSV row (built in one buffer) against the same row by snprintf, for rows of random values with
// the hard ones mixed in (half-way cases, NaN, -0, values too long for the fast path), and rows wide
// enough to fill the buffer several times.
TEST(Format, CsvRowEqualsSnprintf) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-300.0, 300.0);
  const double hard[] = {NAN, INFINITY, -0.0, 0.00005, -2.5e-5, 1e21, -1e300, 123456.5, 9.99995, 1e-7};
  int rows = 0;
  for (int n_pcs : {0, 1, 14, 60}) {
    for (int n_dims : {0, 3, 21, 200}) {
      for (int rep = 0; rep < 20; ++rep) {
        std::vector<double> pcs(static_cast<size_t>(n_pcs)), pts(static_cast<size_t>(n_dims));
        for (double& v : pcs) v = rng() % 7 == 0 ? hard[rng() % 10] : u(rng) / std::pow(10.0, static_cast<int>(rng() % 6));
        for (double& v : pts) v = rng() % 7 == 0 ? hard[rng() % 10] : u(rng);
        const double t = rep * 0.0166666;
        auto num = [](const char* fmt, double v) {
          char b[512];
          std::snprintf(b, sizeof b, fmt, v);
          return std::isfinite(v) ? std::string(b) : std::string("nan");
        };
        std::string want = num("%.6f", t);
        for (double v : pcs) want += "," + num("%.6g", v);
        for (double v : pts) want += "," + num("%.4f", v);
        want += "\n";
        std::string got = "prefix,";
        io::append_csv_row(got, t, pcs.data(), n_pcs, pts.data(), n_dims);
        ASSERT_EQ(got, "prefix," + want) << n_pcs << " PCs, " << n_dims << " points, rep " << rep;
        ++rows;
      }
    }
  }
  EXPECT_EQ(rows, 320);
}

// A frame's JSON (the server's and the JSONL sink's message) against one built independently, value
// by value with snprintf: the same bytes for random frames, a model without lips (aperture null),
// frames without controls, VRM0 and VRM1 viseme names, and a rig's renames that need escaping.
namespace {
std::string reference_json(const engine::FaceFrame& f, const engine::FrameLayout& l) {
  auto num = [](const char* fmt, double v) {
    char b[64];
    std::snprintf(b, sizeof b, fmt, v);
    return std::isfinite(v) ? std::string(b) : std::string("nan");
  };
  auto esc = [](const std::string& in) {
    std::string o;
    for (unsigned char u : in) {
      if (u == '"' || u == '\\') o += std::string("\\") + static_cast<char>(u);
      else if (u < 0x20) {
        char b[8];
        std::snprintf(b, sizeof b, "\\u%04x", u);
        o += b;
      } else o += static_cast<char>(u);
    }
    return o;
  };
  std::string s = "{\"frame\":" + std::to_string(f.index);
  s += ",\"pose_time_s\":" + num("%.6f", f.pose_time_s) + ",\"capture_time_s\":" + num("%.6f", f.capture_time_s);
  s += ",\"pose_capture_time_s\":" + num("%.6f", f.pose_capture_time_s) + ",\"emit_time_s\":" + num("%.6f", f.emit_time_s);
  s += std::string(",\"speech\":") + (f.speech ? "true" : "false") + ",\"energy_db\":" + num("%.2f", f.energy_db);
  s += ",\"aperture_mm\":" + (std::isnan(f.aperture_mm) ? std::string("null") : num("%.4f", f.aperture_mm)) + ",\"pcs\":[";
  for (int k = 0; k < f.n_pcs; ++k) s += (k ? "," : "") + num("%.6g", f.pcs[k]);
  s += "],\"points\":{";
  for (int d = 0; d < f.n_dims; ++d) s += (d ? ",\"" : "\"") + l.point_columns[d] + "\":" + num("%.4f", f.points[d]);
  s += "}";
  if (l.controls && f.has_controls) {
    s += ",\"blendshapes\":{";
    for (size_t i = 0; i < l.blendshapes.size(); ++i)
      s += (i ? ",\"" : "\"") + esc(l.name(l.blendshapes[i], l.name_set)) + "\":" + num("%.4f", f.controls[l.blendshapes[i]]);
    s += "},\"visemes\":{";
    for (size_t i = 0; i < l.visemes.size(); ++i)
      s += (i ? ",\"" : "\"") + esc(l.name(l.visemes[i], l.name_set)) + "\":" + num("%.4f", f.controls[l.visemes[i]]);
    s += "}";
  }
  return s + "}";
}
}  // namespace

TEST(Format, JsonFrameEqualsIndependentReference) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-300.0, 300.0), c01(0.0, 1.0);
  engine::FrameLayout layout;
  layout.point_columns = {"UL_x", "UL_y", "UL_z", "LL_x", "LL_y", "LL_z", "T1_z"};
  layout.n_pcs = 14;
  for (int c = 0; c < models::kNumControls; ++c) (models::is_viseme(c) ? layout.visemes : layout.blendshapes).push_back(c);
  int compared = 0;
  for (int variant = 0; variant < 4; ++variant) {
    layout.controls = variant != 1;
    layout.name_set = variant == 2 ? "vrm0" : "";
    if (variant == 3) {
      layout.rename[models::kJawOpen] = "Jaw \"open\"\\\x01";
      layout.rename[layout.visemes.front()] = "v\x1f";
    }
    for (int i = 0; i < 500; ++i) {
      engine::FaceFrame f;
      f.index = static_cast<int64_t>(rng()) * (i % 3 == 0 ? 1000003 : 1);
      f.pose_time_s = std::fabs(u(rng)) * 100, f.capture_time_s = u(rng), f.pose_capture_time_s = u(rng), f.emit_time_s = u(rng);
      f.speech = i % 2;
      f.energy_db = -std::fabs(u(rng)) / 3;
      f.aperture_mm = i % 5 == 0 ? NAN : u(rng) / 10;
      f.n_pcs = layout.n_pcs;
      f.n_dims = static_cast<int>(layout.point_columns.size());
      for (int k = 0; k < f.n_pcs; ++k) f.pcs[k] = u(rng) * std::pow(10.0, i % 7 - 4);
      for (int d = 0; d < f.n_dims; ++d) f.points[d] = u(rng) / 7;
      f.has_controls = i % 4 != 1;
      for (int c = 0; c < models::kNumControls; ++c) f.controls[c] = static_cast<float>(c01(rng));
      ASSERT_EQ(io::json_frame(f, layout), reference_json(f, layout)) << "variant " << variant << " frame " << i;
      ++compared;
    }
  }
  EXPECT_EQ(compared, 2000);
}
