#include "cue_text.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>

#include <nlohmann/json.hpp>

namespace speechface::io {
namespace {

std::string seconds(double s) {  // Rhubarb's centiseconds, "0.35"
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", s);
  return b;
}

std::string xml_escaped(const std::string& s) {
  std::string o;
  for (char c : s) {
    switch (c) {
      case '&': o += "&amp;"; break;
      case '<': o += "&lt;"; break;
      case '>': o += "&gt;"; break;
      case '"': o += "&quot;"; break;
      case '\'': o += "&apos;"; break;
      default: o += c;
    }
  }
  return o;
}

std::string preston_blair(char shape) {
  switch (shape) {
    case 'A': return "MBP";
    case 'B': return "etc";
    case 'C': return "E";
    case 'D': return "AI";
    case 'E': return "O";
    case 'F': return "U";
    case 'G': return "FV";
    case 'H': return "L";
    default: return "rest";
  }
}

}  // namespace

CueFormat parse_cue_format(const std::string& name) {
  if (name == "tsv") return CueFormat::kTsv;
  if (name == "json") return CueFormat::kJson;
  if (name == "xml") return CueFormat::kXml;
  if (name == "dat") return CueFormat::kDat;
  throw std::invalid_argument("--format must be tsv, json, xml or dat, got '" + name + "'");
}

std::string format_cues(const std::vector<models::MouthCue>& cues, CueFormat format, const std::string& sound_file,
                        double duration_s, double dat_fps, bool pb) {
  if (!cues.empty()) duration_s = cues.back().end_s;  // the end on the cues' 10 ms grid, everywhere
  std::string o;
  switch (format) {
    case CueFormat::kTsv:
      for (const auto& c : cues) o += seconds(c.start_s) + "\t" + c.shape + "\n";
      o += seconds(duration_s) + "\tX\n";
      return o;
    case CueFormat::kJson: {
      // Rhubarb's layout, one cue a line; the path escaped by a JSON library
      o = "{\n  \"metadata\": {\n    \"soundFile\": " + nlohmann::json(sound_file).dump() + ",\n    \"duration\": " + seconds(duration_s) +
          "\n  },\n  \"mouthCues\": [\n";
      for (size_t i = 0; i < cues.size(); ++i)
        o += std::string("    { \"start\": ") + seconds(cues[i].start_s) + ", \"end\": " + seconds(cues[i].end_s) + ", \"value\": \"" +
             cues[i].shape + "\" }" + (i + 1 < cues.size() ? ",\n" : "\n");
      return o + "  ]\n}\n";
    }
    case CueFormat::kXml:
      o = "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<rhubarbResult>\n  <metadata>\n    <soundFile>" + xml_escaped(sound_file) +
          "</soundFile>\n    <duration>" + seconds(duration_s) + "</duration>\n  </metadata>\n  <mouthCues>\n";
      for (const auto& c : cues)
        o += "    <mouthCue start=\"" + seconds(c.start_s) + "\" end=\"" + seconds(c.end_s) + "\">" + c.shape + "</mouthCue>\n";
      return o + "  </mouthCues>\n</rhubarbResult>\n";
    case CueFormat::kDat: {
      if (!(dat_fps >= 24 && dat_fps <= 100)) throw std::invalid_argument("--fps for .dat must be between 24 and 100 (as Rhubarb's)");
      const auto frame = [&](double t) { return 1 + static_cast<int>(dat_fps * t); };
      const auto name = [&](char s) { return pb ? preston_blair(s) : std::string(1, s); };
      o = "MohoSwitch1\n";
      int last = 0;
      for (const auto& c : cues) {
        const int f = frame(c.start_s);
        if (f == last) continue;  // two cues in one frame: the first is shown
        o += std::to_string(f) + " " + name(c.shape) + "\n";
        last = f;
      }
      int end = frame(duration_s);
      if (end == last) ++end;
      return o + std::to_string(end) + " " + name('X') + "\n";
    }
  }
  return o;
}

}  // namespace speechface::io
