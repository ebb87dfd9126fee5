// `speechface analyze`: per-frame energy and LSFs of a speech file; `speechface similarity`: the
// visual phoneme similarity table (Table 1) of a labelled model.
#include <cstdio>

#include "commands.h"
#include "common.h"
#include "io/corpus.h"
#include "io/temp_file.h"

namespace speechface::cli {
namespace {

struct AnalyzeFlags {
  std::string audio, out;
  AnalysisFlags analysis;
};

int cmd_analyze(const std::string& audio, const std::string& out, const AnalysisFlags& af) {
  dsp::LsfAnalyzer check;
  check.prepare(af.cfg);
  const auto f = io::analyze_audio_file(audio, af.cfg, note);
  io::AtomicFile file(out);
  auto& os = file.stream();
  os << "time_s,energy_db";
  for (int k = 0; k < f.order; ++k) os << ",lsf" << (k + 1);
  os << "\n";
  for (int64_t t = 0; t < f.n_frames; ++t) {
    os << fmt(t / af.cfg.frame_rate_hz, "%.6f") << "," << fmt(f.energy_db[t], "%.3f");
    for (int k = 0; k < f.order; ++k) os << "," << fmt(f.lsf(t)[k], "%.7f");
    os << "\n";
  }
  file.commit();
  note("analyze: wrote " + std::to_string(f.n_frames) + " frames to " + out);
  return 0;
}

int cmd_similarity(const std::string& model_path) {
  const auto model = models::load_model(model_path);
  if (const auto n = models::model_note(model, model_path); !n.empty()) note("speechface: note: " + n);
  if (!model.has_labels())
    throw std::runtime_error(model_path + ": trained without phone labels, so it has no visual phoneme similarity matrix "
                             "(train on a labelled corpus, e.g. ../shared/data/fixtures/hprc/labelled.tsv)");
  const auto rows = models::similarity_table(model, 3);
  std::printf("Top three visually most similar phonemes (Eq. 1-3, nu = %g)\n", model.nu);
  std::printf("%-8s %-8s %5s  %-8s %5s  %-8s %5s\n", "phoneme", "closest", "", "2nd", "", "3rd", "");
  for (const auto& r : rows) {
    std::printf("%-8s", r.phone.c_str());
    for (const auto& [p, s] : r.closest) std::printf(" %-8s %5.2f ", p.c_str(), s);
    std::printf("\n");
  }
  return 0;
}

}  // namespace

Subcommand add_analyze(CLI::App& app) {
  auto f = std::make_shared<AnalyzeFlags>();
  auto* analyze = app.add_subcommand("analyze", "per-frame energy and LSFs of a speech file");
  analyze->add_option("--audio", f->audio, "speech file")->required();
  analyze->add_option("--out", f->out, "CSV to write")->required();
  f->analysis.add(analyze);
  return {analyze, [f] {
            offline_memory();
            return cmd_analyze(f->audio, f->out, f->analysis);
          }};
}

Subcommand add_similarity(CLI::App& app) {
  auto model = std::make_shared<std::string>();
  auto* sim = app.add_subcommand("similarity", "print the visual phoneme similarity table (Table 1)");
  sim->add_option("--model", *model, "model file")->required();
  return {sim, [model] { return cmd_similarity(*model); }};
}

}  // namespace speechface::cli
