// `speechface train`: manifests of audio + trajectories (+ labels) -> a model file.
#include <chrono>

#include "commands.h"
#include "common.h"
#include "io/corpus.h"

namespace speechface::cli {
namespace {

struct TrainFlags {
  std::vector<std::string> manifests;
  std::string out;
  AnalysisFlags analysis;
  models::TrainConfig train;
  FitFlags fit;
  std::string weights_from;  // a model whose Eq. 5 weights this one takes
};

int run_train(const TrainFlags& f) {
  const auto t0 = std::chrono::steady_clock::now();
  FitFlags fit = f.fit;
  if (!f.weights_from.empty()) fit.mode = "off";
  auto model = train_on(f.manifests, f.analysis.cfg, f.train, fit);
  if (!f.weights_from.empty()) {
    const auto from = models::load_model(f.weights_from);
    if (!from.codebook.has_lsf_weights())
      throw std::runtime_error("--weights-from " + f.weights_from + ": that model has no fitted Eq. 5 weights");
    if (from.codebook.lsf_order != model.codebook.lsf_order)
      throw std::runtime_error("--weights-from " + f.weights_from + ": its LPC order " + std::to_string(from.codebook.lsf_order) +
                               " is not this model's " + std::to_string(model.codebook.lsf_order));
    model.codebook.lsf_weight = from.codebook.lsf_weight;
    model.codebook.fitted_energy_weight = from.codebook.fitted_energy_weight;
    note("train: Eq. 5 weights from " + f.weights_from);
  }
  io::save_model(model, f.out);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  note("train: wrote " + f.out + " (" + std::to_string(model.codebook.n_codewords()) + " codewords, " +
       std::to_string(model.pca.n_components) + " PCs) in " + fmt(secs, "%.2f") + " s");
  return 0;
}

}  // namespace

Subcommand add_train(CLI::App& app) {
  auto f = std::make_shared<TrainFlags>();
  auto* train = app.add_subcommand("train", "train a model on manifests of audio + trajectories (+ labels)");
  train->add_option("--manifest", f->manifests, "manifest TSV (repeatable)")->required();
  train->add_option("--out", f->out, "model file to write")->required();
  f->analysis.add(train);
  f->fit.add(train);
  train->add_option("--weights-from", f->weights_from, "take Eq. 5's fitted weights from this model file (instead of --fit-weights)");
  auto& tc = f->train;
  train->add_option("--pca-variance", tc.pca_variance, "fraction of variance the PCs keep")->capture_default_str()->check(CLI::Range(0.5, 1.0));
  train->add_option("--max-pcs", tc.max_components, "cap on the number of PCs (0 = none)")->capture_default_str();
  train->add_option("--normalise", tc.normalisation, "utterance | none: per-utterance mean pose removal")->capture_default_str();
  train->add_option("--segment-frames", tc.auto_segment_frames, "automatic segment length (frames) without labels")
      ->capture_default_str()->check(CLI::Range(1, 1000));
  return {train, [f] {
            offline_memory();
            return run_train(*f);
          }};
}

}  // namespace speechface::cli
