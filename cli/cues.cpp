// `speechface cues`: mouth cues in Rhubarb Lip Sync's shapes and file formats (models/cues.h,
// io/cue_text.h), from the live engine's frames of a recording, through the C API (the frames the
// Python package's Frames.cues gives for the same samples).
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "common.h"
#include "io/cue_text.h"
#include "io/files.h"
#include "io/platform.h"
#include "models/cues.h"
#include "speechface/speechface.hpp"

namespace speechface::cli {
namespace {

struct CuesFlags {
  std::string audio, model, format = "tsv", out;
  double fps = 24;
  bool preston_blair = false, low_latency = false;
};

int cmd_cues(const CuesFlags& f) {
  const auto fmt_ = io::parse_cue_format(f.format);
  io::AudioInfo info;
  const std::vector<float> samples = io::read_audio(f.audio, 0, &info);
  if (samples.empty()) throw std::runtime_error(f.audio + ": no samples");
  const double rate = info.source_rate_hz, duration_s = static_cast<double>(samples.size()) / rate;
  const Model model = f.model.empty() ? Model::builtin() : Model::load(f.model);
  Options o;
  o.low_latency = f.low_latency;
  Stream stream(model, rate, o);
  std::vector<speechface_frame> frames;
  for (size_t i = 0; i < samples.size(); i += 4096)  // one thread: no queue (speechface_stream_process)
    stream.process(samples.data() + i, std::min<size_t>(4096, samples.size() - i), frames);
  stream.finish();
  stream.process(nullptr, 0, frames);
  std::vector<char> shapes;
  for (const auto& fr : frames) shapes.push_back(models::mouth_shape(fr.controls, fr.speech != 0));
  const auto cues = models::mouth_cues(shapes, 60.0, duration_s, f.fps);
  std::error_code ec;
  const auto abs = std::filesystem::absolute(io::platform::native_path(f.audio), ec).u8string();
  const std::string text = io::format_cues(cues, fmt_, ec ? f.audio : std::string(abs.begin(), abs.end()), duration_s, f.fps, f.preston_blair);
  if (f.out.empty()) {
    std::fwrite(text.data(), 1, text.size(), stdout);
    if (std::fflush(stdout) != 0) throw std::runtime_error("stdout: write failed");
  } else {
    io::AtomicFile file(f.out);
    file.stream() << text;
    file.commit();
    note("cues: wrote " + std::to_string(cues.size()) + " cues (" + std::to_string(shapes.size()) + " frames, " +
         fmt(duration_s, "%.2f") + " s) to " + f.out);
  }
  return 0;
}

}  // namespace

Subcommand add_cues(CLI::App& app) {
  auto f = std::make_shared<CuesFlags>();
  auto* c = app.add_subcommand("cues", "mouth cues (Rhubarb Lip Sync's shapes A-F, X) in its TSV, JSON, XML or Moho .dat formats");
  c->add_option("--audio", f->audio, "speech file (any rate libsndfile reads)")->required();
  c->add_option("--model", f->model, "model file (default: the built-in model)");
  c->add_option("--format", f->format, "tsv | json | xml | dat")->capture_default_str();
  c->add_option("--fps", f->fps, "the animation's frame rate: every cue holds at least one frame of it; .dat's frames (24-100)")
      ->capture_default_str();
  c->add_flag("--preston-blair", f->preston_blair, ".dat: Preston Blair's drawing names (MBP etc E AI O U rest) for the letters");
  c->add_flag("--low-latency", f->low_latency, "the low-latency preset (as live --low-latency)");
  c->add_option("--out", f->out, "file to write (default stdout)");
  return {c, [f] { return cmd_cues(*f); }};
}

}  // namespace speechface::cli
