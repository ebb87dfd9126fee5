// Offline throughput, training time, and accuracy against latency, on STEM-E2VA.
//
//   bench_offline throughput   per speaker: train on <SPK>-train, then analysis + synthesis of the whole
//                              dev set in memory, single thread; seconds of audio per CPU second
//                              (x real time) for K = 20 (default), 256 (the earlier default) and the whole-codebook softmax.
//   bench_offline train        the 14-minute corpus (all.tsv): load (decode, resample, analyse, read
//                              trajectories) and train (PCA, codebook, similarity) timed apart.
//   bench_offline accuracy     per-speaker models, dev sets: lower-lip and aperture correlation for
//                              every smoother setting, with the latency each adds to a live stream.
// Output: key=value lines, for bench/run.sh.
#include <time.h>

#include <chrono>
#include <cstdio>
#include <string>
#include <vector>

#include "io/corpus.h"

using namespace speechface;

namespace {
std::string data_dir() {
  const char* env = std::getenv("SPEECHFACE_DATA");
  return env ? env : SPEECHFACE_DATA_DIR;
}
double thread_cpu_s() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + ts.tv_nsec * 1e-9;
}
double wall_s() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

struct Loaded {
  std::vector<io::ManifestRow> rows;
  std::vector<std::string> cols;
  std::vector<models::TrainUtterance> utts;
};
Loaded load(const std::vector<std::string>& manifests) {
  Loaded l;
  std::vector<std::string> paths;
  for (const auto& m : manifests) paths.push_back(data_dir() + "/stem-e2va/" + m);
  l.rows = io::read_manifests(paths);
  l.cols = io::common_columns(l.rows);
  io::CorpusConfig cc;
  for (const auto& r : l.rows) l.utts.push_back(io::load_utterance(r, l.cols, cc));
  return l;
}
models::Model train(const Loaded& l) { return models::train(l.utts, l.cols, dsp::AnalysisConfig{}, models::TrainConfig{}); }
const char* kSpeakers[] = {"CXY", "DPM", "JJW"};
}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc > 1 ? argv[1] : "";
  if (!io::file_exists(data_dir() + "/stem-e2va/all.tsv")) {
    std::fprintf(stderr, "bench_offline: no STEM-E2VA data at %s (set SPEECHFACE_DATA)\n", data_dir().c_str());
    return 2;
  }
  if (mode == "throughput") {
    for (const char* spk : kSpeakers) {
      const auto model = train(load({std::string(spk) + "-train.tsv"}));
      const auto dev = io::read_manifests({data_dir() + "/stem-e2va/" + spk + "-dev.tsv"});
      std::vector<std::vector<float>> audio;
      double audio_s = 0;
      for (const auto& r : dev) {
        audio.push_back(io::read_audio(r.audio, 16000));
        audio_s += audio.back().size() / 16000.0;
      }
      for (int k : {20, 256, 0}) {
        models::SynthConfig sc;
        sc.weighter.max_candidates = k;
        double best = 1e30, analysis_s = 0;
        for (int rep = 0; rep < 3; ++rep) {  // best of three
          const double c0 = thread_cpu_s();
          double a_s = 0;
          for (const auto& x : audio) {
            const double a0 = thread_cpu_s();
            const auto f = dsp::analyze_signal(x, model.analysis);
            a_s += thread_cpu_s() - a0;
            const auto r = models::synthesize(model, f, nullptr, sc);
            if (r.n_frames == 0) return 1;
          }
          const double c = thread_cpu_s() - c0;
          if (c < best) {
            best = c;
            analysis_s = a_s;
          }
        }
        std::printf("mode=throughput speaker=%s codewords=%lld candidates=%d audio_s=%.1f cpu_s=%.3f x_realtime=%.0f "
                    "analysis_cpu_s=%.3f us_per_frame=%.1f\n",
                    spk, static_cast<long long>(model.codebook.n_codewords()), k, audio_s, best, audio_s / best, analysis_s,
                    1e6 * best / (audio_s * 60.0));
      }
    }
    return 0;
  }
  if (mode == "train") {
    for (int rep = 0; rep < 3; ++rep) {
      const double w0 = wall_s(), c0 = thread_cpu_s();
      const auto l = load({"all.tsv"});
      const double w1 = wall_s(), c1 = thread_cpu_s();
      const auto model = train(l);
      const double w2 = wall_s(), c2 = thread_cpu_s();
      double audio_s = 0;
      for (const auto& u : l.utts) audio_s += u.features.n_frames / 60.0;
      std::printf("mode=train rep=%d utterances=%zu audio_min=%.1f codewords=%lld pcs=%d load_wall_s=%.2f load_cpu_s=%.2f "
                  "train_wall_s=%.2f train_cpu_s=%.2f total_wall_s=%.2f\n",
                  rep, l.utts.size(), audio_s / 60.0, static_cast<long long>(model.codebook.n_codewords()),
                  model.pca.n_components, w1 - w0, c1 - c0, w2 - w1, c2 - c1, w2 - w0);
    }
    return 0;
  }
  if (mode == "accuracy") {
    struct Setting {
      const char* name;
      dsp::SmootherKind kind;
      double ms;
      int candidates;
    };
    const std::vector<Setting> settings = {
        {"none", dsp::SmootherKind::kNone, 100, 20},
        {"causal-triangular-50ms", dsp::SmootherKind::kCausalTriangular, 50, 20},
        {"causal-triangular-66.6ms", dsp::SmootherKind::kCausalTriangular, 66.6, 20},
        {"causal-triangular-83.3ms", dsp::SmootherKind::kCausalTriangular, 83.3, 20},
        {"causal-triangular-100ms", dsp::SmootherKind::kCausalTriangular, 100, 20},
        {"held-triangular-100ms", dsp::SmootherKind::kHeldTriangular, 100, 20},
        {"causal-triangular-133.3ms", dsp::SmootherKind::kCausalTriangular, 133.3, 20},
        {"causal-triangular-166.6ms", dsp::SmootherKind::kCausalTriangular, 166.6, 20},
        {"triangular-100ms", dsp::SmootherKind::kTriangular, 100, 20},
        {"spline-100ms", dsp::SmootherKind::kSpline, 100, 20},
        {"causal-triangular-100ms-K256", dsp::SmootherKind::kCausalTriangular, 100, 256},
        {"causal-triangular-100ms-whole", dsp::SmootherKind::kCausalTriangular, 100, 0},
    };
    std::vector<models::Model> models;
    std::vector<std::vector<io::ManifestRow>> devs;
    for (const char* spk : kSpeakers) {
      models.push_back(train(load({std::string(spk) + "-train.tsv"})));
      devs.push_back(io::read_manifests({data_dir() + "/stem-e2va/" + spk + "-dev.tsv"}));
    }
    for (const auto& s : settings) {
      double ll = 0, ap = 0, ul = 0;
      int delay = 0;
      for (size_t i = 0; i < models.size(); ++i) {
        io::EvalConfig ec;
        ec.synth.smoother = s.kind;
        ec.synth.triangle_ms = s.ms;
        ec.synth.spline_knot_ms = s.ms;
        ec.synth.weighter.max_candidates = s.candidates;
        const auto rep = io::evaluate(models[i], devs[i], ec);
        ll += rep.mean.lower / 3;
        ul += rep.mean.upper / 3;
        ap += rep.mean.aperture / 3;
        if (s.kind == dsp::SmootherKind::kCausalTriangular) delay = dsp::triangle_delay_frames(s.ms, 60.0);
        if (s.kind == dsp::SmootherKind::kHeldTriangular) delay = std::max(0, dsp::triangle_delay_frames(s.ms, 60.0) - 1);
      }
      const bool live = s.kind == dsp::SmootherKind::kCausalTriangular || s.kind == dsp::SmootherKind::kHeldTriangular ||
                        s.kind == dsp::SmootherKind::kNone;
      std::printf("mode=accuracy setting=%s live=%d smoother_delay_ms=%.1f lower=%.3f upper=%.3f aperture=%.3f\n", s.name,
                  live ? 1 : 0, live ? 1000.0 * delay / 60.0 : -1.0, ll, ul, ap);
    }
    return 0;
  }
  std::fprintf(stderr, "usage: bench_offline throughput|train|accuracy\n");
  return 2;
}
