#include "plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "files.h"

namespace speechface::io {
namespace {
std::string short_num(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}
}  // namespace

void write_svg_plot(const std::string& path, const std::string& title, const std::vector<double>& t,
                    const std::vector<Series>& series, const std::vector<bool>& shade) {
  const double W = 960, H = 200.0 * series.size() + 60, left = 70, right = 20, top = 40, panel = 200;
  AtomicFile f(path);
  auto& o = f.stream();
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='12'>\n";
  o << "<rect width='100%' height='100%' fill='white'/>\n<text x='" << left << "' y='24' font-size='15'>" << title << "</text>\n";
  const double t0 = t.empty() ? 0 : t.front(), t1 = t.empty() ? 1 : std::max(t.back(), t0 + 1e-6);
  auto X = [&](double x) { return left + (x - t0) / (t1 - t0) * (W - left - right); };
  for (size_t p = 0; p < series.size(); ++p) {
    const auto& s = series[p];
    const double y_top = top + p * panel, h = panel - 30;
    double lo = 1e300, hi = -1e300;
    for (double v : s.y) if (std::isfinite(v)) { lo = std::min(lo, v); hi = std::max(hi, v); }
    if (!(hi > lo)) { lo -= 1; hi += 1; }
    auto Y = [&](double v) { return y_top + h - (v - lo) / (hi - lo) * h; };
    for (size_t i = 0; i + 1 < shade.size() && i + 1 < t.size(); ++i)
      if (shade[i]) o << "<rect x='" << X(t[i]) << "' y='" << y_top << "' width='" << X(t[i + 1]) - X(t[i]) << "' height='" << h << "' fill='#eef4ff'/>\n";
    o << "<rect x='" << left << "' y='" << y_top << "' width='" << W - left - right << "' height='" << h << "' fill='none' stroke='#888'/>\n";
    o << "<text x='" << left + 6 << "' y='" << y_top + 14 << "'>" << s.name << "</text>\n";
    o << "<text x='4' y='" << y_top + 10 << "'>" << short_num(hi) << "</text><text x='4' y='" << y_top + h << "'>" << short_num(lo) << "</text>\n";
    o << "<polyline fill='none' stroke='" << s.colour << "' stroke-width='1.5' points='";
    for (size_t i = 0; i < s.y.size() && i < t.size(); ++i)
      if (std::isfinite(s.y[i])) o << X(t[i]) << "," << Y(s.y[i]) << " ";
    o << "'/>\n";
  }
  o << "<text x='" << left << "' y='" << H - 8 << "'>time (s): " << short_num(t0) << " .. " << short_num(t1) << "; shaded = speech frames</text>\n";
  o << "</svg>\n";
  f.commit();
}

}  // namespace speechface::io
