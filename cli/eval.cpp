// `speechface eval`: the paper's Table 2 on a manifest, or for unseen speakers (--leave-one-speaker-out).
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "common.h"
#include "io/corpus.h"

namespace speechface::cli {
namespace {

int cmd_eval(const std::string& model_path, const std::vector<std::string>& manifests, SynthFlags& sfl, bool text,
             bool json, io::EvalConfig ec) {
  ec.synth = sfl.resolve();
  const auto model = models::load_model(model_path);
  if (const auto n = models::model_note(model, model_path); !n.empty()) note("speechface: note: " + n);
  ec.text = text;
  if (text && !model.has_labels()) throw std::runtime_error("--text: model " + model_path + " was trained without labels");
  const auto rows = io::read_manifests(manifests);
  const auto rep = io::evaluate(model, rows, ec, note);
  if (json) {
    nlohmann::json j;
    auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
    j["model"] = model_path;
    j["smoother"] = sfl.smoother;
    j["text"] = text;
    j["lower_column"] = rep.lower_column;
    j["upper_column"] = rep.upper_column;
    for (const auto& s : rep.utterances)
      j["utterances"].push_back({{"utt", s.utt}, {"whole", num(s.whole)}, {"lower", num(s.lower)}, {"upper", num(s.upper)},
                                 {"aperture", num(s.aperture)}, {"jaw_open", num(s.jaw_open)}, {"viseme_aa", num(s.viseme_aa)},
                                 {"speech_frames", s.n_speech_frames}});
    j["mean"] = {{"whole", num(rep.mean.whole)}, {"lower", num(rep.mean.lower)}, {"upper", num(rep.mean.upper)},
                 {"aperture", num(rep.mean.aperture)}, {"jaw_open", num(rep.mean.jaw_open)},
                 {"viseme_aa", num(rep.mean.viseme_aa)}, {"utterances", rep.utterances.size()}};
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("%-24s %8s %8s %8s %8s %8s %8s %7s\n", "utterance", "whole", "lower", "upper", "aperture", "jawOpen", "aa", "frames");
  for (const auto& s : rep.utterances)
    std::printf("%-24s %8s %8s %8s %8s %8s %8s %7lld\n", s.utt.c_str(), fmt(s.whole, "%.3f").c_str(), fmt(s.lower, "%.3f").c_str(),
                fmt(s.upper, "%.3f").c_str(), fmt(s.aperture, "%.3f").c_str(), fmt(s.jaw_open, "%.3f").c_str(),
                fmt(s.viseme_aa, "%.3f").c_str(), static_cast<long long>(s.n_speech_frames));
  std::printf("%-24s %8s %8s %8s %8s %8s %8s %7lld\n", "MEAN", fmt(rep.mean.whole, "%.3f").c_str(), fmt(rep.mean.lower, "%.3f").c_str(),
              fmt(rep.mean.upper, "%.3f").c_str(), fmt(rep.mean.aperture, "%.3f").c_str(), fmt(rep.mean.jaw_open, "%.3f").c_str(),
              fmt(rep.mean.viseme_aa, "%.3f").c_str(), static_cast<long long>(rep.mean.n_speech_frames));
  std::printf("(lower = %s, upper = %s, aperture = %s - %s, jawOpen/aa: controls vs true aperture; smoother %s, %s)\n", rep.lower_column.c_str(),
              rep.upper_column.c_str(), rep.upper_column.c_str(), rep.lower_column.c_str(), sfl.smoother.c_str(),
              text ? "text-assisted" : "text-free");
  return 0;
}

// --leave-one-speaker-out: one manifest per speaker ("TRAIN.tsv" or "TRAIN.tsv:EVAL.tsv"); for each,
// a model trained on the others' TRAIN parts (default training settings) is evaluated on its EVAL
// part (or the whole manifest): what every unseen user gets.
int cmd_eval_loso(const std::vector<std::string>& manifests, SynthFlags& sfl, bool json, io::EvalConfig ec,
                  const dsp::AnalysisConfig& analysis, const FitFlags& fit) {
  if (manifests.size() < 2) throw std::runtime_error("--leave-one-speaker-out needs a --manifest per speaker (at least 2)");
  ec.synth = sfl.resolve();
  struct Part { std::string train, eval; };
  std::vector<Part> parts;
  for (const auto& m : manifests) {
    const auto colon = m.find(':');
    parts.push_back(colon == std::string::npos ? Part{m, m} : Part{m.substr(0, colon), m.substr(colon + 1)});
  }
  nlohmann::json j;
  auto num = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  double sum[4] = {0, 0, 0, 0};
  std::vector<std::string> lines;
  for (size_t held = 0; held < parts.size(); ++held) {
    std::vector<std::string> train;
    for (size_t i = 0; i < parts.size(); ++i)
      if (i != held) train.push_back(parts[i].train);
    note("eval: leave out " + parts[held].eval + ": training on the other " + std::to_string(train.size()));
    const auto model = train_on(train, analysis, models::TrainConfig{}, fit);  // its weights fitted on these speakers only
    const auto rep = io::evaluate(model, io::read_manifests({parts[held].eval}), ec, note);
    const double v[4] = {rep.mean.whole, rep.mean.lower, rep.mean.upper, rep.mean.aperture};
    for (int k = 0; k < 4; ++k) sum[k] += v[k];
    j["held_out"].push_back({{"manifest", parts[held].eval}, {"whole", num(v[0])}, {"lower", num(v[1])}, {"upper", num(v[2])},
                             {"aperture", num(v[3])}, {"jaw_open", num(rep.mean.jaw_open)}, {"utterances", rep.utterances.size()}});
    char b[512];
    std::snprintf(b, sizeof b, "%-32s %8s %8s %8s %8s %8s", parts[held].eval.substr(parts[held].eval.rfind('/') + 1).c_str(),
                  fmt(v[0], "%.3f").c_str(), fmt(v[1], "%.3f").c_str(), fmt(v[2], "%.3f").c_str(), fmt(v[3], "%.3f").c_str(),
                  fmt(rep.mean.jaw_open, "%.3f").c_str());
    lines.push_back(b);
  }
  const double n = static_cast<double>(parts.size());
  j["mean"] = {{"whole", num(sum[0] / n)}, {"lower", num(sum[1] / n)}, {"upper", num(sum[2] / n)}, {"aperture", num(sum[3] / n)}};
  j["smoother"] = sfl.smoother;
  j["window_ms"] = analysis.window_ms;
  if (json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("%-32s %8s %8s %8s %8s %8s\n", "held-out speaker", "whole", "lower", "upper", "aperture", "jawOpen");
  for (const auto& l : lines) std::printf("%s\n", l.c_str());
  std::printf("%-32s %8s %8s %8s %8s\n", "MEAN", fmt(sum[0] / n, "%.3f").c_str(), fmt(sum[1] / n, "%.3f").c_str(),
              fmt(sum[2] / n, "%.3f").c_str(), fmt(sum[3] / n, "%.3f").c_str());
  std::printf("(each trained on the other speakers' manifests, default settings but a %s ms window; smoother %s, text-free)\n",
              fmt(analysis.window_ms, "%g").c_str(), sfl.smoother.c_str());
  return 0;
}

struct EvalFlags {
  std::string model;
  std::vector<std::string> manifests;
  bool text = false, json = false, loso = false;
  io::EvalConfig eval;
  SynthFlags synth;
  AnalysisFlags analysis;  // the models --leave-one-speaker-out trains
  FitFlags fit;            // and how their Eq. 5 weights are fitted
};

}  // namespace

Subcommand add_eval(CLI::App& app) {
  auto f = std::make_shared<EvalFlags>();
  auto* eval = app.add_subcommand("eval", "the paper's Table 2 on a manifest");
  auto& ec = f->eval;
  eval->add_option("--model", f->model, "model file (not with --leave-one-speaker-out)");
  eval->add_option("--manifest", f->manifests, "manifest TSV (repeatable; with --leave-one-speaker-out one per speaker, TRAIN.tsv[:EVAL.tsv])")->required();
  auto* loso = eval->add_flag("--leave-one-speaker-out", f->loso, "train on all manifests but one, evaluate on that one, for each: unseen speakers");
  eval->add_flag("--text,!--no-text", f->text, "use the labels (text-assisted); default --no-text");
  eval->add_flag("--json", f->json, "print JSON");
  eval->add_option("--lower-lip", ec.table2.lower_lip, "lower lip point name")->capture_default_str();
  eval->add_option("--upper-lip", ec.table2.upper_lip, "upper lip point name")->capture_default_str();
  eval->add_option("--axis", ec.table2.vertical_axis, "vertical axis (default: z if present, else y)");
  eval->add_option("--speech-below-peak-db", ec.table2.mask.below_peak_db, "speech = median-filtered energy above peak - this")->capture_default_str();
  f->synth.add(eval);
  // A model file carries its own analysis settings; only the models trained here take these.
  for (auto* o : f->analysis.add(eval)) o->needs(loso);
  f->fit.add(eval)->needs(loso);
  return {eval, [f] {
            offline_memory();
            if (f->loso) return cmd_eval_loso(f->manifests, f->synth, f->json, f->eval, f->analysis.cfg, f->fit);
            if (f->model.empty()) throw std::runtime_error("eval: --model is required (or --leave-one-speaker-out)");
            return cmd_eval(f->model, f->manifests, f->synth, f->text, f->json, f->eval);
          }};
}

}  // namespace speechface::cli
