// speechface CLI: what several subcommands share (notes on stderr, signals, models, the analysis and
// synthesis flags, training from manifests).
#pragma once

#include <CLI/CLI.hpp>
#include <atomic>
#include <functional>
#include <string>
#include <vector>

#include "dsp/analysis.h"
#include "engine/stream.h"
#include "models/fit.h"
#include "models/controls.h"
#include "models/model.h"
#include "models/synth.h"
#include "models/trainer.h"

namespace speechface::cli {

// A subcommand: its CLI11 app (its flags bound to a struct its file owns) and what to run once parsed.
struct Subcommand {
  CLI::App* app = nullptr;
  std::function<int()> run;
};

void note(const std::string& s);                           // one line on stderr
std::string fmt(double v, const char* f = "%.6g");        // "nan" for non-finite
// SIGINT / SIGTERM set g_signal (live, serve, latency stop gracefully on it).
extern std::atomic<int> g_signal;
void install_signals();
// Offline commands' large buffers from a heap that grows in big steps (io/platform_linux.cpp).
void offline_memory();
// The model file at path, or the built-in model (embedded in the library) when path is empty.
const models::Model& load_model_or_builtin(const std::string& path);
// engine::resolve_preset for the command line: with low_latency, a note when the model runs without
// a 20 ms twin and its window is longer.
engine::StreamPreset cli_preset(const models::Model& model, const engine::StreamConfig& config, bool low_latency,
                                const std::string& model_path);
// --controls-config (may be empty) and --no-controls -> the controls settings.
models::ControlsConfig controls_config(const std::string& path, bool disabled);

struct AnalysisFlags {
  dsp::AnalysisConfig cfg;
  std::vector<CLI::Option*> add(CLI::App* app) {
    return {app->add_option("--lpc-order", cfg.lpc_order, "LPC order P")->capture_default_str()->check(CLI::Range(2, dsp::kMaxLpcOrder)),
            app->add_option("--window-ms", cfg.window_ms, "Hamming window length")->capture_default_str()->check(CLI::Range(5.0, 100.0)),
            app->add_option("--preemphasis", cfg.preemphasis, "pre-emphasis coefficient")->capture_default_str()->check(CLI::Range(0.0, 0.99))};
  }
};

struct SynthFlags {
  std::string smoother = "triangular";
  models::SynthConfig cfg;
  void add(CLI::App* app) {
    app->add_option("--smoother", smoother, "triangular | causal-triangular | held-triangular (one frame sooner) | spline | none")->capture_default_str();
    app->add_option("--smoother-ms", cfg.triangle_ms, "triangle length (ms)")->capture_default_str()->check(CLI::Range(1.0, 1000.0));
    app->add_option("--top-n", cfg.top_n, "text-assisted: top-N context-phones (Eq. 4)")->capture_default_str()->check(CLI::Range(1, 1000000));
    app->add_option("--max-candidates", cfg.weighter.max_candidates, "softmax over the K nearest codewords (0 = the whole codebook)")->capture_default_str();
    energy_weight_ = app->add_option("--energy-weight", cfg.weighter.energy_weight,
                                     "beta of Eq. 5's energy term (0 = the paper's Eq. 5; default: the model's fitted beta, else this)")
                         ->capture_default_str()->check(CLI::Range(0.0, 100.0));
    app->add_option("--energy-ref", energy_ref, "energy term's E_ref: utterance (its loudest frame) | live (max(P, loudest so far), as live)")
        ->capture_default_str()->check(CLI::IsMember({"utterance", "live"}));
  }
  std::string energy_ref = "utterance";
  CLI::Option* energy_weight_ = nullptr;
  models::SynthConfig resolve() {
    cfg.smoother = dsp::parse_smoother(smoother);
    cfg.weighter.model_energy_weight = !(energy_weight_ && energy_weight_->count() > 0);
    cfg.energy_ref = energy_ref == "live" ? models::SynthConfig::EnergyRef::kLive : models::SynthConfig::EnergyRef::kUtterance;
    return cfg;
  }
};

// --fit-weights: Eq. 5's a_k and beta fitted across the training speakers (models/fit.h), one
// manifest a speaker or --speaker-from-name's groups. auto: when there are two or more (a model of
// one voice keeps a = 1).
struct FitFlags {
  std::string mode = "auto";
  std::string speaker_from_name;  // a regex on utterance names: its first group names the speaker
  CLI::Option* add(CLI::App* app);
  bool wanted(size_t n_speakers) const;  // throws std::invalid_argument: full/shrink with one speaker
  double shrink() const;
  models::FitConfig config() const;
};

// Manifests (one a speaker) -> a trained model, its Eq. 5 weights fitted as `fit` says (progress on
// stderr).
models::Model train_on(const std::vector<std::string>& manifests, const dsp::AnalysisConfig& analysis, const models::TrainConfig& tc,
                       const FitFlags& fit = {});

}  // namespace speechface::cli
