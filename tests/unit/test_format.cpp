// The CSV's number formatting (exact integer digits, else std::to_chars) against snprintf, the reference:
// live and offline CSVs must stay byte-identical to what they were.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>

#include "engine/frame.h"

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
      engine::append_number(got, v, fmt);
      ASSERT_EQ(got, want) << fmt << " of " << v;
      ++compared;
    }
  }
  EXPECT_EQ(engine::format_number(NAN, "%.4f"), "nan");
  EXPECT_EQ(engine::format_number(INFINITY), "nan");
  EXPECT_EQ(engine::format_number(1.5, "%8.3f"), "   1.500");  // not the fast path: snprintf
  EXPECT_GT(compared, 100000);
}
