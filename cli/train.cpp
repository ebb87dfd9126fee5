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
};

int run_train(const TrainFlags& f) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto model = train_on(f.manifests, f.analysis.cfg, f.train);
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
