// speechface: command-line tool (train, synth, eval, analyze, similarity).
#include <CLI/CLI.hpp>
#include <cerrno>
#include <sys/stat.h>
#include <thread>
#include <mutex>
#include <map>
#include <atomic>
#include <csignal>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>
#include <unistd.h>
#include <malloc.h>
#include <sys/mman.h>

#include "engine/cli/live_cmd.h"
#include "io/corpus.h"
#include "io/files.h"
#include "io/frame_text.h"
#include "io/sinks.h"
#include "io/temp_file.h"
#include "models/model.h"
#include "models/synth.h"
#include "models/trainer.h"

namespace sf = speechface;

namespace {

void note(const std::string& s) { std::cerr << s << "\n"; }

std::string fmt(double v, const char* f = "%.6g") {
  if (!std::isfinite(v)) return "nan";
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

struct AnalysisFlags {
  sf::dsp::AnalysisConfig cfg;
  void add(CLI::App* app) {
    app->add_option("--lpc-order", cfg.lpc_order, "LPC order P")->capture_default_str()->check(CLI::Range(2, sf::dsp::kMaxLpcOrder));
    app->add_option("--window-ms", cfg.window_ms, "Hamming window length")->capture_default_str()->check(CLI::Range(5.0, 100.0));
    app->add_option("--preemphasis", cfg.preemphasis, "pre-emphasis coefficient")->capture_default_str()->check(CLI::Range(0.0, 0.99));
  }
};

struct SynthFlags {
  std::string smoother = "triangular";
  sf::models::SynthConfig cfg;
  void add(CLI::App* app) {
    app->add_option("--smoother", smoother, "triangular | causal-triangular | spline | none")->capture_default_str();
    app->add_option("--smoother-ms", cfg.triangle_ms, "triangle length (ms)")->capture_default_str()->check(CLI::Range(1.0, 1000.0));
    app->add_option("--top-n", cfg.top_n, "text-assisted: top-N context-phones (Eq. 4)")->capture_default_str()->check(CLI::Range(1, 1000000));
    app->add_option("--max-candidates", cfg.weighter.max_candidates, "softmax over the K nearest codewords (0 = the whole codebook)")->capture_default_str();
    app->add_option("--energy-weight", cfg.weighter.energy_weight, "beta of Eq. 5's energy term (0 = the paper's Eq. 5)")
        ->capture_default_str()->check(CLI::Range(0.0, 100.0));
    app->add_option("--continuity-weight", cfg.weighter.continuity_weight, "experimental: pull toward codewords near the previous output (docs/ACCURACY.md)")
        ->capture_default_str()->check(CLI::Range(0.0, 1000.0));
    app->add_option("--energy-ref", energy_ref, "energy term's E_ref: utterance (its loudest frame) | live (max(P, loudest so far), as live)")
        ->capture_default_str()->check(CLI::IsMember({"utterance", "live"}));
  }
  std::string energy_ref = "utterance";
  sf::models::SynthConfig resolve() {
    cfg.smoother = sf::dsp::parse_smoother(smoother);
    cfg.energy_ref = energy_ref == "live" ? sf::models::SynthConfig::EnergyRef::kLive : sf::models::SynthConfig::EnergyRef::kUtterance;
    return cfg;
  }
};

// Manifests -> a trained model (progress on stderr).
sf::models::Model train_on(const std::vector<std::string>& manifests, const sf::dsp::AnalysisConfig& analysis,
                           const sf::models::TrainConfig& tc) {
  const auto rows = sf::io::read_manifests(manifests);
  const auto columns = sf::io::common_columns(rows, note);
  sf::io::CorpusConfig cc;
  cc.analysis = analysis;
  sf::dsp::LsfAnalyzer check;
  check.prepare(cc.analysis);  // validates the analysis settings before any work
  std::vector<sf::models::TrainUtterance> corpus;
  for (size_t i = 0; i < rows.size(); ++i) {
    corpus.push_back(sf::io::load_utterance(rows[i], columns, cc, note));
    if (isatty(2) || i + 1 == rows.size() || (i + 1) % 20 == 0) std::cerr << "\rtrain: analysed " << (i + 1) << "/" << rows.size() << " utterances" << std::flush;
  }
  std::cerr << "\n";
  return sf::models::train(corpus, columns, cc.analysis, tc, [](const std::string& s) { note("train: " + s); });
}

int cmd_train(const std::vector<std::string>& manifests, const std::string& out, AnalysisFlags& af,
              sf::models::TrainConfig& tc) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto model = train_on(manifests, af.cfg, tc);
  sf::io::save_model(model, out);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  note("train: wrote " + out + " (" + std::to_string(model.codebook.n_codewords()) + " codewords, " +
       std::to_string(model.pca.n_components) + " PCs) in " + fmt(secs, "%.2f") + " s");
  return 0;
}

// One file: analysis, synthesis, the CSV (and the controls CSV), each written atomically. `say` gets
// the notes (stderr for one file; nothing per file in a batch). cal: the model's control calibration.
void synth_one(const sf::models::Model& model, const std::string& model_name, const std::string& audio, const std::string& labels_path,
               const sf::models::SynthConfig& cfg, const std::string& out, const std::string& controls_out,
               const sf::models::ControlsConfig& cc, const sf::models::ControlCalibration* cal, const sf::io::Note& say) {
  const auto features = sf::io::analyze_audio_file(audio, model.analysis, say);
  sf::models::Labels labels;
  if (!labels_path.empty()) {
    if (!model.has_labels())
      throw std::runtime_error("--labels: model " + model_name + " was trained without labels (text-free only)");
    labels = sf::io::load_labels_checked(labels_path, features.n_frames / model.analysis.frame_rate_hz);
  }
  const auto r = sf::models::synthesize(model, features, labels_path.empty() ? nullptr : &labels, cfg);
  if (cfg.smoother == sf::dsp::SmootherKind::kCausalTriangular && say)
    say("synth: causal-triangular smoother delay " + std::to_string(r.delay_frames) + " frames (" +
        fmt(1000.0 * r.delay_frames / model.analysis.frame_rate_hz, "%.1f") + " ms), compensated in time_s");
  sf::io::AtomicFile file(out);
  auto& os = file.stream();
  os << sf::io::csv_header(model.point_columns, r.n_pcs);
  std::string rows;  // written 64 KiB at a time
  for (int64_t t = 0; t < r.n_frames; ++t) {
    sf::io::append_csv_row(rows, t / model.analysis.frame_rate_hz, &r.pcs[t * r.n_pcs], r.n_pcs, &r.points[t * r.n_dims], r.n_dims);
    if (rows.size() >= 65536 || t + 1 == r.n_frames) {
      os.write(rows.data(), static_cast<std::streamsize>(rows.size()));
      rows.clear();
    }
  }
  if (!controls_out.empty()) {  // offline controls, one row per 60 Hz frame (the live frames' bs_/vis_ columns)
    const auto layout = sf::engine::make_frame_layout(model.point_columns, r.n_pcs, *cal, cc);
    const auto ctl = sf::models::compute_controls(*cal, cc, model.analysis.frame_rate_hz, -45.0, r.points.data(), r.n_dims,
                                                  features.energy_db.data(), r.n_frames);
    sf::io::AtomicFile cf(controls_out);
    cf.stream() << "time_s" << sf::io::csv_controls_header(layout) << "\n";
    for (int64_t t = 0; t < r.n_frames; ++t)
      cf.stream() << sf::io::format_number(t / model.analysis.frame_rate_hz, "%.6f")
                  << sf::io::csv_controls(layout, &ctl[static_cast<size_t>(t) * sf::models::kNumControls]) << "\n";
    cf.commit();
    if (say) say("synth: wrote " + std::to_string(r.n_frames) + " control rows to " + controls_out);
  }
  file.commit();
  if (say) say("synth: wrote " + std::to_string(r.n_frames) + " frames to " + out);
}

// Offline commands' memory: their buffers (features, PCs, points, CSV) are tens of MB, made once and
// written once. glibc gives each block of 128 KiB and more a fresh mmap, which the kernel then faults
// in 4 KiB at a time, and on a VM faults are dear (bench/RESULTS.md section 10). Instead, blocks up
// to 32 MiB come from the heap, which grows 64 MiB at a time, kept, and asked for transparent huge
// pages (a fault per 2 MiB where the system allows them: THP "madvise" or "always"; nothing changes
// where it does not). Only when the heap is glibc's: under a sanitizer's allocator, nothing is done.
void offline_memory() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);  // glibc's largest
  mallopt(M_TOP_PAD, 64 << 20);
  mallopt(M_TRIM_THRESHOLD, 512 << 20);
  const auto before = reinterpret_cast<uintptr_t>(sbrk(0));
  void* block = malloc(16 << 20);  // grows the heap now, by this and the top pad (neither touched)
  const auto after = reinterpret_cast<uintptr_t>(sbrk(0)), at = reinterpret_cast<uintptr_t>(block);
  const uintptr_t huge = 2u << 20;
  const uintptr_t lo = (at + huge - 1) & ~(huge - 1), hi = after & ~(huge - 1);
  if (block && after >= before + (16u << 20) && at < after && at + (16u << 20) <= after && hi > lo)
    madvise(reinterpret_cast<void*>(lo), hi - lo, MADV_HUGEPAGE);  // a hint: a refusal changes nothing
  free(block);
}

int cmd_synth(const std::string& model_path, const std::string& audio, const std::string& labels_path,
              SynthFlags& sfl, const std::string& out, const std::string& controls_out, const std::string& controls_cfg) {
  auto cfg = sfl.resolve();
  const auto model = sf::models::load_model(model_path);
  if (const auto n = sf::models::model_note(model, model_path); !n.empty()) note("speechface: note: " + n);
  const auto cc = sf::cli::controls_config(controls_cfg, false);
  sf::models::ControlCalibration cal;
  if (!controls_out.empty()) {
    cal = sf::models::calibrate_controls(model);
    note("synth: controls: " + sf::models::describe_support(cal));
  }
  synth_one(model, model_path, audio, labels_path, cfg, out, controls_out, cc, &cal, note);
  return 0;
}

// Batch: every row of a manifest (utt, audio[, labels]) -> OUT_DIR/<utt>.csv (and <utt>.controls.csv),
// on `jobs` threads sharing the model. --shard i/N takes rows i, i+N, i+2N, ... (a Slurm array task or a
// Kubernetes Indexed Job index i of N): the shards of 0..N-1 cover the manifest exactly once. Each file
// is written atomically and is identical to `synth` of that file alone; a failing file is named and the
// others go on (exit 1 at the end if any failed).
int cmd_synth_batch(const std::string& model_path, const std::vector<std::string>& manifests, const std::string& out_dir, int jobs,
                    const std::string& shard, bool text, bool controls, const std::string& controls_cfg, SynthFlags& sfl) {
  auto cfg = sfl.resolve();
  int shard_i = 0, shard_n = 1;
  if (!shard.empty()) {
    char extra = 0;
    if (std::sscanf(shard.c_str(), "%d/%d%c", &shard_i, &shard_n, &extra) != 2 || shard_n < 1 || shard_i < 0 || shard_i >= shard_n)
      throw std::invalid_argument("--shard must be i/N with 0 <= i < N, got '" + shard + "'");
  }
  if (out_dir.empty()) throw std::invalid_argument("--manifest needs --out-dir");
  if (::mkdir(out_dir.c_str(), 0777) != 0 && errno != EEXIST) throw std::runtime_error(out_dir + ": cannot create the output directory");
  const auto model = sf::models::load_model(model_path);
  if (const auto n = sf::models::model_note(model, model_path); !n.empty()) note("speechface: note: " + n);
  if (text && !model.has_labels()) throw std::runtime_error("--text: model " + model_path + " was trained without labels");
  std::vector<sf::io::ManifestRow> rows;
  for (const auto& m : manifests) {
    auto r = sf::io::read_manifest(m, /*need_trajectory=*/false);
    rows.insert(rows.end(), r.begin(), r.end());
  }
  std::vector<size_t> mine;
  for (size_t i = 0; i < rows.size(); ++i)
    if (static_cast<int>(i % static_cast<size_t>(shard_n)) == shard_i) mine.push_back(i);
  {
    std::map<std::string, size_t> seen;  // two rows writing one file would race: refuse up front
    for (size_t i : mine)
      if (!seen.emplace(rows[i].utt, i).second)
        throw std::runtime_error(rows[i].manifest + ":" + std::to_string(rows[i].line) + ": utt '" + rows[i].utt + "' appears twice");
  }
  const auto cc = sf::cli::controls_config(controls_cfg, false);
  sf::models::ControlCalibration cal;
  if (controls) cal = sf::models::calibrate_controls(model);
  if (jobs <= 0) jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  jobs = std::min<int>(jobs, static_cast<int>(std::max<size_t>(1, mine.size())));
  std::atomic<size_t> next{0};
  std::mutex mu;
  std::vector<std::string> failed;
  int64_t done = 0;
  const auto t0 = std::chrono::steady_clock::now();
  auto worker = [&] {
    for (size_t k; (k = next.fetch_add(1)) < mine.size();) {
      const auto& row = rows[mine[k]];
      const std::string out = out_dir + "/" + row.utt + ".csv";
      try {
        synth_one(model, model_path, row.audio, text ? row.labels : std::string(), cfg, out,
                  controls ? out_dir + "/" + row.utt + ".controls.csv" : std::string(), cc, &cal, {});
        std::lock_guard<std::mutex> l(mu);
        ++done;
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> l(mu);
        failed.push_back(row.manifest + ":" + std::to_string(row.line) + " (" + row.utt + "): " + e.what());
      }
    }
  };
  std::vector<std::thread> pool;
  for (int j = 0; j < jobs; ++j) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const auto& f : failed) std::cerr << "speechface: error: " << f << "\n";
  note("synth: " + std::to_string(done) + " of " + std::to_string(mine.size()) + " files" +
       (shard_n > 1 ? " (shard " + shard + " of " + std::to_string(rows.size()) + " rows)" : std::string()) + " to " + out_dir +
       " on " + std::to_string(jobs) + " threads in " + fmt(secs, "%.2f") + " s" +
       (failed.empty() ? std::string() : "; " + std::to_string(failed.size()) + " failed"));
  return failed.empty() ? 0 : 1;
}

int cmd_eval(const std::string& model_path, const std::vector<std::string>& manifests, SynthFlags& sfl, bool text,
             bool json, sf::io::EvalConfig ec) {
  ec.synth = sfl.resolve();
  const auto model = sf::models::load_model(model_path);
  if (const auto n = sf::models::model_note(model, model_path); !n.empty()) note("speechface: note: " + n);
  ec.text = text;
  if (text && !model.has_labels()) throw std::runtime_error("--text: model " + model_path + " was trained without labels");
  const auto rows = sf::io::read_manifests(manifests);
  const auto rep = sf::io::evaluate(model, rows, ec, note);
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
int cmd_eval_loso(const std::vector<std::string>& manifests, SynthFlags& sfl, bool json, sf::io::EvalConfig ec) {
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
    const auto model = train_on(train, sf::dsp::AnalysisConfig{}, sf::models::TrainConfig{});
    const auto rep = sf::io::evaluate(model, sf::io::read_manifests({parts[held].eval}), ec, note);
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
  if (json) {
    std::cout << j.dump(2) << "\n";
    return 0;
  }
  std::printf("%-32s %8s %8s %8s %8s %8s\n", "held-out speaker", "whole", "lower", "upper", "aperture", "jawOpen");
  for (const auto& l : lines) std::printf("%s\n", l.c_str());
  std::printf("%-32s %8s %8s %8s %8s\n", "MEAN", fmt(sum[0] / n, "%.3f").c_str(), fmt(sum[1] / n, "%.3f").c_str(),
              fmt(sum[2] / n, "%.3f").c_str(), fmt(sum[3] / n, "%.3f").c_str());
  std::printf("(each trained on the other speakers' manifests, default settings; smoother %s, text-free)\n", sfl.smoother.c_str());
  return 0;
}

int cmd_analyze(const std::string& audio, const std::string& out, AnalysisFlags& af) {
  sf::dsp::LsfAnalyzer check;
  check.prepare(af.cfg);
  const auto f = sf::io::analyze_audio_file(audio, af.cfg, note);
  sf::io::AtomicFile file(out);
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
  const auto model = sf::models::load_model(model_path);
  if (const auto n = sf::models::model_note(model, model_path); !n.empty()) note("speechface: note: " + n);
  if (!model.has_labels())
    throw std::runtime_error(model_path + ": trained without phone labels, so it has no visual phoneme similarity matrix "
                             "(train on a labelled corpus, e.g. ../shared/data/fixtures/hprc/labelled.tsv)");
  const auto rows = sf::models::similarity_table(model, 3);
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

int main(int argc, char** argv) {
  CLI::App app{"speechface: speech-driven face point trajectories (Arslan & Talkin)"};
  app.require_subcommand(1);

  auto* train = app.add_subcommand("train", "train a model on manifests of audio + trajectories (+ labels)");
  std::vector<std::string> manifests;
  std::string out, model, audio, labels;
  AnalysisFlags af;
  sf::models::TrainConfig tc;
  train->add_option("--manifest", manifests, "manifest TSV (repeatable)")->required();
  train->add_option("--out", out, "model file to write")->required();
  af.add(train);
  train->add_option("--pca-variance", tc.pca_variance, "fraction of variance the PCs keep")->capture_default_str()->check(CLI::Range(0.5, 1.0));
  train->add_option("--max-pcs", tc.max_components, "cap on the number of PCs (0 = none)")->capture_default_str();
  train->add_option("--normalise", tc.normalisation, "utterance | none: per-utterance mean pose removal")->capture_default_str();
  std::vector<int> segment_frames;
  train->add_option("--segment-frames", segment_frames, "automatic segment length (frames) without labels, default 5; several (5,15): mixed in one codebook")
      ->delimiter(',');

  auto* synth = app.add_subcommand("synth", "synthesize PCs and face points for a speech file");
  SynthFlags sfl;
  synth->add_option("--model", model, "model file")->required();
  synth->add_option("--audio", audio, "speech file (any rate/format libsndfile reads)");
  synth->add_option("--labels", labels, "phone labels 'start_s end_s label' (text-assisted)");
  synth->add_option("--out", out, "CSV to write");
  std::vector<std::string> synth_manifests;
  std::string out_dir, shard;
  int jobs = 1;
  bool synth_text = false, batch_controls = false;
  synth->add_option("--manifest", synth_manifests, "batch: manifest TSV (utt, audio[, labels]; repeatable) instead of --audio");
  synth->add_option("--out-dir", out_dir, "batch: write <utt>.csv here");
  synth->add_option("--jobs", jobs, "batch: files at once (0 = one per core)")->capture_default_str()->check(CLI::Range(0, 1024));
  synth->add_option("--shard", shard, "batch: only rows i, i+N, ... (i/N: a Slurm array or Kubernetes Indexed Job index)");
  synth->add_flag("--text", synth_text, "batch: use the manifest's labels (text-assisted)");
  synth->add_flag("--controls", batch_controls, "batch: also write <utt>.controls.csv");
  std::string controls_out, synth_controls_cfg;
  synth->add_option("--controls-out", controls_out, "also write the avatar controls (time_s, bs_<ARKit>, vis_<VRM1>) per frame to this CSV");
  synth->add_option("--controls-config", synth_controls_cfg, "JSON: per-control gain, smoothing_ms, rename");
  sfl.add(synth);

  auto* eval = app.add_subcommand("eval", "the paper's Table 2 on a manifest");
  bool text = false, json = false;
  sf::io::EvalConfig ec;
  bool loso = false;
  eval->add_option("--model", model, "model file (not with --leave-one-speaker-out)");
  eval->add_option("--manifest", manifests, "manifest TSV (repeatable; with --leave-one-speaker-out one per speaker, TRAIN.tsv[:EVAL.tsv])")->required();
  eval->add_flag("--leave-one-speaker-out", loso, "train on all manifests but one, evaluate on that one, for each: unseen speakers");
  eval->add_flag("--text,!--no-text", text, "use the labels (text-assisted); default --no-text");
  eval->add_flag("--json", json, "print JSON");
  eval->add_option("--lower-lip", ec.table2.lower_lip, "lower lip point name")->capture_default_str();
  eval->add_option("--upper-lip", ec.table2.upper_lip, "upper lip point name")->capture_default_str();
  eval->add_option("--axis", ec.table2.vertical_axis, "vertical axis (default: z if present, else y)");
  eval->add_option("--speech-below-peak-db", ec.table2.mask.below_peak_db, "speech = median-filtered energy above peak - this")->capture_default_str();
  SynthFlags efl;
  efl.add(eval);

  auto* analyze = app.add_subcommand("analyze", "per-frame energy and LSFs of a speech file");
  AnalysisFlags aaf;
  analyze->add_option("--audio", audio, "speech file")->required();
  analyze->add_option("--out", out, "CSV to write")->required();
  aaf.add(analyze);

  auto* sim = app.add_subcommand("similarity", "print the visual phoneme similarity table (Table 1)");
  sim->add_option("--model", model, "model file")->required();

  auto* live = app.add_subcommand("live", "the live engine: microphone (or file) -> 60 Hz face frames");
  sf::cli::LiveOptions lo;
  live->add_option("--model", lo.model, "model file (default: the built-in model)");
  live->add_option("--backend", lo.backend, "portaudio | rtaudio")->capture_default_str();
  live->add_option("--device", lo.device, "input device name (substring) or index; default input if empty");
  live->add_option("--rate", lo.rate_hz, "device rate in Hz (0 = device default)")->capture_default_str();
  live->add_option("--block", lo.block_frames, "device buffer in frames")->capture_default_str()->check(CLI::Range(16, 8192));
  live->add_option("--sink", lo.sink, "csv | jsonl | udp://host:port | osc://host:port | vmc://host[:port] (VMC protocol, port 39539)")->capture_default_str();
  live->add_option("--vmc-names", lo.sink_options.vmc_names, "vmc:// name set: vrm0 (A I U E O) | vrm1 (aa ih ou ee oh) | arkit (blendshapes)")
      ->capture_default_str()->check(CLI::IsMember({"vrm0", "vrm1", "arkit"}));
  live->add_option("--controls-config", lo.controls_config, "JSON: per-control gain, smoothing_ms, rename (docs in README)");
  live->add_flag("--no-controls", lo.no_controls,
                 "leave the avatar controls out (frames then carry points, PCs, aperture only). Controls: ARKit jawOpen "
                 "mouthClose mouthFunnel mouthPucker mouthStretch/Smile/LowerDown/UpperUp Left/Right, visemes aa ih ou ee oh; "
                 "width-based ones need LC/RC corner points, rounding needs protrusion (x) or corners; the measures a "
                 "model supports are printed at start");
  live->add_option("--out", lo.out, "write the csv/jsonl frames to this file instead of stdout");
  live->add_option("--duration", lo.duration_s, "stop after this many seconds (a file: of its audio; 0 = until SIGINT / end of input)")->capture_default_str();
  live->add_option("--input", lo.input, "a speech file instead of a device");
  live->add_flag("--realtime", lo.realtime, "pace --input in real time (default: as fast as possible)");
  live->add_flag("--list-devices", lo.list_devices, "print what each backend sees and exit");
  live->add_option("--record", lo.record, "also write the 16 kHz input the pipeline analysed to this WAV");
  live->add_option("--smoother-ms", lo.stream.triangle_ms, "causal triangle length (ms)")->capture_default_str()->check(CLI::Range(1.0, 1000.0));
  live->add_option("--speech-threshold-db", lo.stream.speech_threshold_db, "speech flag: frame energy above this dBFS")->capture_default_str();
  live->add_flag("--quiet", lo.quiet, "no budget or summary on stderr");
  bool low_latency = false;
  live->add_flag("--low-latency", low_latency,
                 "64-frame device buffer and a 66.6 ms causal triangle (1 frame delay): budget ~36 ms at 16 kHz when "
                 "the device (a JACK server: its period) delivers 64 frames at a time, aperture r about 0.02 below the default "
                 "(bench/RESULTS.md)");
  live->add_option("--max-candidates", lo.stream.weighter.max_candidates, "softmax over the K nearest codewords (0 = whole codebook)")
      ->capture_default_str()->check(CLI::Range(0, 1 << 30));

  auto* demo = app.add_subcommand("demo", "built-in model + built-in speech through the live pipeline in real time");
  sf::cli::DemoOptions dopt;
  demo->add_flag("--mic", dopt.mic, "use the default microphone instead of built-in speech");
  demo->add_option("--model", dopt.model, "model file (default: the built-in model)");
  demo->add_option("--out", dopt.out, "frames to this file (default stdout)");
  demo->add_option("--sink", dopt.sink, "csv | jsonl | udp://host:port | osc://host:port | vmc://host[:port]")->capture_default_str();
  demo->add_option("--vmc-names", dopt.sink_options.vmc_names, "vmc:// name set: vrm0 | vrm1 | arkit")
      ->capture_default_str()->check(CLI::IsMember({"vrm0", "vrm1", "arkit"}));
  demo->add_option("--controls-config", dopt.controls_config, "JSON: per-control gain, smoothing_ms, rename");
  demo->add_option("--controls-svg", dopt.controls_svg, "SVG plot of the controls beside the aperture")->capture_default_str();
  demo->add_option("--svg", dopt.svg, "SVG plot of the lip trajectories")->capture_default_str();
  demo->add_option("--text", dopt.text, "what the built-in voice says");
  demo->add_option("--duration", dopt.duration_s, "with --mic: seconds to listen")->capture_default_str();

  auto* serve = app.add_subcommand("serve", "HTTP + WebSocket avatar-feed server and browser viewer (docs/PROTOCOL.md)");
  sf::cli::ServeOptions so;
  serve->add_option("--listen", so.listen, "host:port to listen on (loopback by default; port 0 = any free)")->capture_default_str();
  serve->add_option("--model", so.model, "model file (default: the built-in model)");
  serve->add_option("--threads", so.server.threads, "analysis threads")->capture_default_str()->check(CLI::Range(1, 256));
  serve->add_option("--max-streams", so.server.max_streams, "streams at once (more: HTTP 503 / close 1013)")->capture_default_str()
      ->check(CLI::Range(1, 100000));
  serve->add_option("--allow-origin", so.server.allow_origins,
                    "also accept WebSocket upgrades from this browser Origin (e.g. https://app.example; repeatable; '*' = any)")
      ->allow_extra_args(false);
  serve->add_option("--allow-host", so.server.allow_hosts,
                    "also answer requests whose Host is this name (name or name:port; repeatable; '*' = any, behind a proxy)")
      ->allow_extra_args(false);
  serve->add_option("--token", so.server.token, "require 'Authorization: Bearer TOKEN' or ?token=TOKEN (not for /healthz)");
  serve->add_option("--web-dir", so.server.web_dir, "viewer files (default: installed share/speechface/web, else web/)");
  serve->add_option("--max-message-bytes", so.server.max_message_bytes, "largest WebSocket message (close 1009 above)")
      ->capture_default_str()->check(CLI::Range(1024, 64 << 20));
  serve->add_option("--max-candidates", so.server.stream.weighter.max_candidates, "softmax over the K nearest codewords")
      ->capture_default_str()->check(CLI::Range(0, 1 << 30));
  serve->add_option("--controls-config", so.controls_config, "JSON: per-control gain, smoothing_ms, rename");
  serve->add_option("--send-queue-frames", so.server.send_queue_frames, "frames waiting for a slow client; beyond: dropped, counted")
      ->capture_default_str()->check(CLI::Range(1, 100000));
  serve->add_flag("--mic", so.server.mic, "also serve the server's microphone at WS /frames?source=mic");
  serve->add_option("--backend", so.server.mic_backend, "--mic: portaudio | rtaudio")->capture_default_str();
  serve->add_option("--device", so.server.mic_device, "--mic: input device name or index");

  auto* latency = app.add_subcommand("latency", "how late the mouth moves, measured from outside: tone bursts through JACK into the live engine");
  sf::cli::LatencyOptions lat;
  latency->add_flag("--jack-dummy", lat.jack_dummy, "start a JACK dummy server of our own at --rate / --period (and stop it after)");
  latency->add_option("--rate", lat.rate_hz, "--jack-dummy: its rate (default 48000); else checked against the running server")
      ->check(CLI::IsMember({16000, 22050, 32000, 44100, 48000, 96000}));
  latency->add_option("--period", lat.period_frames, "--jack-dummy: JACK period in frames")->capture_default_str()->check(CLI::Range(16, 4096));
  latency->add_option("--backend", lat.backend, "portaudio | rtaudio")->capture_default_str()->check(CLI::IsMember({"portaudio", "rtaudio"}));
  latency->add_option("--device", lat.device, "capture this device and play the bursts out of the sound card (acoustic loopback)");
  latency->add_option("--bursts", lat.bursts, "tone bursts, at random intervals of 0.4-0.8 s")->capture_default_str()->check(CLI::Range(1, 10000));
  latency->add_option("--block", lat.block_frames, "device buffer in frames (default: live's, 256; 64 with --low-latency)")->check(CLI::Range(16, 8192));
  latency->add_flag("--low-latency", lat.low_latency, "live's --low-latency setting");
  latency->add_option("--model", lat.model, "model file (default: the built-in model)");
  latency->add_option("--svg", lat.svg, "also write the latencies as an SVG histogram");
  latency->add_option("--seed", lat.seed, "burst intervals' random seed")->capture_default_str();
  latency->add_flag("--json", lat.json, "one JSON object: bursts, detected, p50_ms, p99_ms, max_ms, budget_ms, capture_stamps, ...");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  // A closed stdout or a file-size limit becomes a failed write (EPIPE, EFBIG) reported as an error,
  // not a silent death by signal; an interrupt removes any half-written temporary file (live
  // replaces this with its own graceful stop).
  signal(SIGPIPE, SIG_IGN);
  signal(SIGXFSZ, SIG_IGN);
  sf::io::install_temp_file_cleanup();
  if (low_latency) sf::cli::apply_low_latency(lo, live->count("--block") > 0, live->count("--smoother-ms") > 0);
  try {
    if (!segment_frames.empty()) {
      tc.auto_segment_frames = segment_frames[0];
      tc.more_segment_frames.assign(segment_frames.begin() + 1, segment_frames.end());
    }
    if (*train || *synth || *eval || *analyze) offline_memory();
    if (*train) return cmd_train(manifests, out, af, tc);
    if (*synth && !synth_manifests.empty()) {
      if (!audio.empty() || !out.empty()) throw std::invalid_argument("synth: --manifest (batch) or --audio/--out (one file), not both");
      return cmd_synth_batch(model, synth_manifests, out_dir, jobs, shard, synth_text, batch_controls, synth_controls_cfg, sfl);
    }
    if (*synth && (audio.empty() || out.empty())) throw std::invalid_argument("synth: --audio and --out are required (or --manifest and --out-dir)");
    if (*synth) return cmd_synth(model, audio, labels, sfl, out, controls_out, synth_controls_cfg);
    if (*eval && loso) return cmd_eval_loso(manifests, efl, json, ec);
    if (*eval && model.empty()) throw std::runtime_error("eval: --model is required (or --leave-one-speaker-out)");
    if (*eval) return cmd_eval(model, manifests, efl, text, json, ec);
    if (*analyze) return cmd_analyze(audio, out, aaf);
    if (*sim) return cmd_similarity(model);
    if (*live) return sf::cli::run_live(lo);
    if (*demo) return sf::cli::run_demo(dopt);
    if (*serve) return sf::cli::run_serve(so);
    if (*latency) return sf::cli::run_latency(lat);
  } catch (const std::exception& e) {
    std::cerr.clear();  // an audio library's thread cancelled mid-write may have set badbit (live_cmd.cpp)
    std::cerr << "speechface: error: " << e.what() << "\n";
    return 1;
  }
  return 1;
}
