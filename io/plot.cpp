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

void write_svg_histogram(const std::string& path, const std::string& title, const std::string& x_label,
                         const std::vector<double>& values, double bin_width, const std::vector<Marker>& markers) {
  const double W = 720, H = 320, left = 60, right = 20, top = 40, bottom = 50;
  double lo = 0, hi = 1;
  for (double v : values) hi = std::max(hi, v);
  for (const auto& m : markers) hi = std::max(hi, m.x);
  hi = std::ceil(hi / bin_width + 1) * bin_width;
  const size_t n_bins = static_cast<size_t>(std::llround((hi - lo) / bin_width));
  std::vector<int> count(n_bins, 0);
  for (double v : values)
    if (std::isfinite(v)) ++count[std::min(n_bins - 1, static_cast<size_t>(std::max(0.0, (v - lo) / bin_width)))];
  const int max_count = std::max(1, *std::max_element(count.begin(), count.end()));
  auto X = [&](double x) { return left + (x - lo) / (hi - lo) * (W - left - right); };
  auto Y = [&](double c) { return H - bottom - c / max_count * (H - top - bottom); };
  AtomicFile f(path);
  auto& o = f.stream();
  o << "<svg xmlns='http://www.w3.org/2000/svg' width='" << W << "' height='" << H << "' font-family='sans-serif' font-size='12'>\n";
  o << "<rect width='100%' height='100%' fill='white'/>\n<text x='" << left << "' y='24' font-size='15'>" << title << "</text>\n";
  for (size_t b = 0; b < n_bins; ++b)
    if (count[b])
      o << "<rect x='" << X(lo + b * bin_width) << "' y='" << Y(count[b]) << "' width='" << X(bin_width) - X(0) - 1 << "' height='"
        << Y(0) - Y(count[b]) << "' fill='#4a7fd4'/>\n";
  o << "<line x1='" << left << "' y1='" << Y(0) << "' x2='" << W - right << "' y2='" << Y(0) << "' stroke='#888'/>\n";
  for (double x = lo; x <= hi + 1e-9; x += bin_width * std::max(1.0, std::round(n_bins / 10.0)))
    o << "<text x='" << X(x) - 8 << "' y='" << Y(0) + 16 << "'>" << short_num(x) << "</text>\n";
  o << "<text x='4' y='" << Y(max_count) + 4 << "'>" << max_count << "</text><text x='4' y='" << Y(0) << "'>0</text>\n";
  int row = 0;
  for (const auto& m : markers) {
    o << "<line x1='" << X(m.x) << "' y1='" << top << "' x2='" << X(m.x) << "' y2='" << Y(0) << "' stroke='" << m.colour
      << "' stroke-dasharray='4 3' stroke-width='1.5'/>\n";
    o << "<text x='" << X(m.x) + 4 << "' y='" << top + 14 + 14 * row++ << "' fill='" << m.colour << "'>" << m.name << "</text>\n";
  }
  o << "<text x='" << left << "' y='" << H - 12 << "'>" << x_label << " (" << values.size() << " values, bins of " << short_num(bin_width)
    << ")</text>\n</svg>\n";
  f.commit();
}

}  // namespace speechface::io
