// speechface io: a small SVG line plot (lip trajectories of the demo).
#pragma once

#include <string>
#include <vector>

namespace speechface::io {

struct Series {
  std::string name, colour;
  std::vector<double> y;
};

// Written atomically; throws naming the path on failure.
void write_svg_plot(const std::string& path, const std::string& title, const std::vector<double>& t_s,
                    const std::vector<Series>& series, const std::vector<bool>& shade = {});

// A histogram of values (bins of bin_width), with labelled vertical markers (e.g. the budget).
struct Marker {
  std::string name, colour;
  double x;
};
void write_svg_histogram(const std::string& path, const std::string& title, const std::string& x_label,
                         const std::vector<double>& values, double bin_width, const std::vector<Marker>& markers = {});

}  // namespace speechface::io
