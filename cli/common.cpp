#include "common.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <regex>
#include <iostream>
#include <memory>

#include "io/corpus.h"
#include "io/files.h"
#include "io/platform.h"

namespace speechface::cli {

void note(const std::string& s) { std::cerr << s << "\n"; }

std::string fmt(double v, const char* f) {
  if (!std::isfinite(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

std::atomic<int> g_signal{0};
namespace {
void on_signal(int sig) { g_signal.store(sig); }
}  // namespace

void install_signals() {
  io::platform::on_interrupt(&on_signal, false);
  io::platform::ignore_write_signals();  // a closed stdout becomes EPIPE on write: the sink reports it
}

void offline_memory() { io::platform::offline_memory(); }

const models::Model& load_model_or_builtin(const std::string& path) {
  if (path.empty()) return models::builtin_model();
  static std::vector<std::unique_ptr<models::Model>> loaded;  // kept for the process (CLI: one or two)
  loaded.push_back(std::make_unique<models::Model>(models::load_model(path)));
  if (const auto n = models::model_note(*loaded.back(), path); !n.empty()) std::cerr << "speechface: note: " << n << "\n";
  return *loaded.back();
}

engine::StreamPreset cli_preset(const models::Model& model, const engine::StreamConfig& config, bool low_latency,
                                const std::string& model_path) {
  const auto p = engine::resolve_preset(model, config, low_latency);
  if (low_latency && p.model == &model && model.analysis.window_ms > 20.0 + 1e-9)
    std::cerr << "speechface: note: --low-latency keeps " << (model_path.empty() ? "the model" : model_path) << "'s "
              << model.analysis.window_ms << " ms analysis window (a model trained with --window-ms 20 answers "
              << (model.analysis.window_ms - 20.0) / 2 << " ms sooner; docs/ACCURACY.md section 6)\n";
  return p;
}

models::ControlsConfig controls_config(const std::string& path, bool disabled) {
  models::ControlsConfig c;
  if (!path.empty()) c = models::parse_controls_config(io::read_text_file(path), path);
  if (disabled) c.enabled = false;
  return c;
}

models::Model train_on(const std::vector<std::string>& manifests, const dsp::AnalysisConfig& analysis, const models::TrainConfig& tc,
                       const FitFlags& fit) {
  std::vector<io::ManifestRow> rows;
  std::vector<size_t> speaker_of;  // one manifest per speaker, or --speaker-from-name's groups
  std::vector<std::string> speaker_names;
  std::regex speaker_re;
  if (!fit.speaker_from_name.empty()) {
    try {
      speaker_re = std::regex(fit.speaker_from_name);
    } catch (const std::regex_error& e) {
      throw std::invalid_argument("--speaker-from-name '" + fit.speaker_from_name + "': not a regular expression (" + e.what() + ")");
    }
  }
  for (size_t m = 0; m < manifests.size(); ++m)
    for (auto& r : io::read_manifests({manifests[m]})) {
      std::string name = manifests[m];
      if (!fit.speaker_from_name.empty()) {
        std::smatch match;
        if (!std::regex_search(r.utt, match, speaker_re))
          throw std::invalid_argument("--speaker-from-name '" + fit.speaker_from_name + "' does not match utterance '" + r.utt +
                                      "' (" + r.manifest + " line " + std::to_string(r.line) + ")");
        name = match.size() > 1 ? match[1].str() : match[0].str();
      }
      const auto at = std::find(speaker_names.begin(), speaker_names.end(), name);
      speaker_of.push_back(static_cast<size_t>(at - speaker_names.begin()));
      if (at == speaker_names.end()) speaker_names.push_back(name);
      rows.push_back(std::move(r));
    }
  const auto columns = io::common_columns(rows, note);
  io::CorpusConfig cc;
  cc.analysis = analysis;
  dsp::LsfAnalyzer check;
  check.prepare(cc.analysis);  // validates the analysis settings before any work
  std::vector<models::TrainUtterance> corpus;
  for (size_t i = 0; i < rows.size(); ++i) {
    corpus.push_back(io::load_utterance(rows[i], columns, cc, note));
    if (io::platform::stderr_is_terminal() || i + 1 == rows.size() || (i + 1) % 20 == 0) std::cerr << "\rtrain: analysed " << (i + 1) << "/" << rows.size() << " utterances" << std::flush;
  }
  std::cerr << "\n";
  auto model = models::train(corpus, columns, cc.analysis, tc, [](const std::string& s) { note("train: " + s); });
  if (!fit.wanted(speaker_names.size())) return model;
  std::vector<std::vector<const models::TrainUtterance*>> speakers(speaker_names.size());
  for (size_t i = 0; i < corpus.size(); ++i) speakers[speaker_of[i]].push_back(&corpus[i]);
  const auto r = models::fit_eq5_weights(speakers, columns, cc.analysis, tc, fit.config(), [](const std::string& s) { note("train: " + s); });
  model.codebook.lsf_weight = r.lsf_weight;
  model.codebook.fitted_energy_weight = r.energy_weight;
  std::string a;
  for (float v : r.lsf_weight) a += (a.empty() ? "" : " ") + fmt(v, "%.3g");
  std::string who;  // one manifest each, or the names --speaker-from-name found
  for (const auto& n : speaker_names) who += (who.empty() ? "" : ", ") + n;
  if (fit.speaker_from_name.empty()) who = "one manifest each";
  note("train: Eq. 5 weights fitted across " + std::to_string(speaker_names.size()) + " speakers (" + who + ") in " +
       fmt(r.seconds, "%.1f") + " s, " + std::to_string(r.evaluations) + " evaluations: inner cross-speaker aperture r " +
       fmt(r.r_before, "%.4f") + " -> " + fmt(r.r_after, "%.4f") + (fit.shrink() != 1.0 ? " (shrunk a^" + fmt(fit.shrink(), "%g") + ")" : "") +
       "; a = [" + a + "], beta = " + fmt(r.energy_weight, "%.3f"));
  return model;
}

CLI::Option* FitFlags::add(CLI::App* app) {
  app->add_option("--speaker-from-name", speaker_from_name,
                  "the fit's speakers from each utterance's name: this regular expression's first group (or match), "
                  "e.g. '^([A-Z]{3})' (default: one manifest a speaker)");
  return app->add_option("--fit-weights", mode,
                  "Eq. 5's per-LSF weights and beta, fitted across speakers (one manifest each, or --speaker-from-name): auto (two or more) | "
                  "off | full | shrink=X (a^X)")
      ->capture_default_str()
      ->check([](const std::string& v) {
        return v == "auto" || v == "off" || v == "full" || v.rfind("shrink=", 0) == 0 ? std::string() : "expected auto, off, full or shrink=X";
      });
}

double FitFlags::shrink() const {
  if (mode.rfind("shrink=", 0) != 0) return 1.0;
  double x = 0;
  try {
    x = std::stod(mode.substr(7));
  } catch (const std::exception&) {
    x = -1;
  }
  if (!(x > 0 && x <= 1)) throw std::invalid_argument("--fit-weights " + mode + ": X must be in (0, 1]");
  return x;
}

bool FitFlags::wanted(size_t n_speakers) const {
  if (mode == "off") return false;
  if (mode == "auto") return n_speakers >= 2;
  if (n_speakers < 2)
    throw std::invalid_argument("--fit-weights " + mode + " needs two or more speakers: one --manifest each, or --speaker-from-name");
  return true;
}

models::FitConfig FitFlags::config() const {
  models::FitConfig c;
  c.shrink = shrink();
  return c;
}


}  // namespace speechface::cli
