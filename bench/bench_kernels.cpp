// Per-frame kernels and the weighter against its floor, measured side by side in one run.
//
// Floor: one plain read of the codebook's bytes (LSF + PC vectors, fp32), the memory-bound minimum
// for a pass over every codeword. Weighter: the optimised Eq. 5-8 (blocked SIMD distances, exact
// K-nearest selection, softmax on K = 256), the same with the softmax over the whole codebook, and
// the deliberately plain double-precision transcription (models::reference_weigh). Codebooks of
// 1k-64k codewords at orders 16 and 20 are made of real LSF frames (STEM-E2VA speech), queried with
// real frames of another utterance.
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <memory>
#include <vector>

#include <speex/speex_resampler.h>

#include "dsp/analysis.h"
#include "dsp/decimator.h"
#include "dsp/smoother.h"
#include "engine/frame.h"
#include "io/frame_text.h"
#include "io/files.h"
#include "models/weighter.h"

using namespace speechface;

namespace {
std::string data_dir() {
  const char* env = std::getenv("SPEECHFACE_DATA");
  return env ? env : SPEECHFACE_DATA_DIR;
}

dsp::AnalysisConfig config_for(int order) {
  dsp::AnalysisConfig c;
  c.lpc_order = order;
  if (order == 16) c.window_ms = 25.0;
  return c;
}

// Real LSF frames of the given utterances at this order (random ordered LSFs when data is absent).
std::vector<double> real_frames(int order, const std::vector<std::string>& utts) {
  std::vector<double> out;
  for (const auto& u : utts) {
    const std::string path = data_dir() + "/stem-e2va/audio/" + u + ".wav";
    if (!io::file_exists(path)) {
      std::fprintf(stderr, "bench_kernels: %s missing, skipped\n", path.c_str());
      continue;
    }
    const auto f = dsp::analyze_signal(io::read_audio(path, 16000), config_for(order));
    for (int64_t t = 0; t < f.n_frames; ++t)
      if (f.energy_db[t] > -50) out.insert(out.end(), f.lsf(t), f.lsf(t) + order);
  }
  if (out.empty()) {
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> u(0, 3.14159);
    for (int i = 0; i < 2000; ++i) {
      std::vector<double> l(order);
      for (double& v : l) v = u(rng);
      dsp::enforce_lsf_order(l.data(), order, 0.005);
      out.insert(out.end(), l.begin(), l.end());
    }
  }
  return out;
}

const std::vector<std::string> kCodebookUtts = {"CXYFNE01", "CXYFIA02", "CXYFMJ03", "DPMNE04", "DPMIS05", "JJWMMA06",
                                               "JJWMIJ07", "CXYFMS08", "DPMIA09", "JJWMNE01"};

struct Fixture {
  models::Codebook cb;
  std::vector<double> queries;  // real frames of a held-out utterance
  int order;
};

const Fixture& fixture(int n, int order) {
  static std::map<std::pair<int, int>, Fixture> cache;
  auto key = std::make_pair(n, order);
  auto it = cache.find(key);
  if (it != cache.end()) return it->second;
  static std::map<int, std::vector<double>> frames, queries;
  if (!frames.count(order)) {
    frames[order] = real_frames(order, kCodebookUtts);
    queries[order] = real_frames(order, {"CXYFNE10", "DPMIA11"});
  }
  const auto& fr = frames[order];
  const int64_t n_real = static_cast<int64_t>(fr.size()) / order;
  Fixture fx;
  fx.order = order;
  fx.cb.lsf_order = order;
  fx.cb.n_pcs = 14;
  std::mt19937 rng(11);
  std::normal_distribution<double> jitter(0.0, 0.01), g;
  for (int i = 0; i < n; ++i) {  // real frames, reused with a small jitter beyond the ones we have
    std::vector<double> l(fr.begin() + (i % n_real) * order, fr.begin() + (i % n_real + 1) * order);
    if (i >= n_real)
      for (double& v : l) v += jitter(rng);
    dsp::enforce_lsf_order(l.data(), order, 0.005);
    for (double v : l) fx.cb.lsf_rad.push_back(static_cast<float>(v));
    for (int k = 0; k < 14; ++k) fx.cb.pcs.push_back(static_cast<float>(g(rng)));
    fx.cb.segment_of.push_back(i / 5);
  }
  fx.cb.build_search_layout();
  fx.queries = queries[order];
  return cache.emplace(key, std::move(fx)).first->second;
}

void set_counters(benchmark::State& st, const models::Codebook& cb) {
  const double bytes = static_cast<double>(cb.lsf_rad.size() + cb.pcs.size()) * sizeof(float);
  st.counters["codewords"] = static_cast<double>(cb.n_codewords());
  st.counters["codebook_bytes"] = bytes;
  st.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(st.iterations()), benchmark::Counter::kIsRate);
  st.SetBytesProcessed(static_cast<int64_t>(st.iterations() * bytes));
}

// The floor: one plain read of every codebook byte (LSF + PC arrays, fp32), summed so nothing is
// skipped: four independent 8-float accumulators (GCC vectors) so the read, not the add latency,
// bounds it. Built for x86-64-v4 and v3 like the weighter's distance pass.
typedef float v8f __attribute__((vector_size(32)));
#if defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#endif
float read_all(const float* a, size_t n) {
  v8f s0{}, s1{}, s2{}, s3{};
  size_t i = 0;
  for (; i + 32 <= n; i += 32) {
    v8f x0, x1, x2, x3;
    std::memcpy(&x0, a + i, 32);
    std::memcpy(&x1, a + i + 8, 32);
    std::memcpy(&x2, a + i + 16, 32);
    std::memcpy(&x3, a + i + 24, 32);
    s0 += x0;
    s1 += x1;
    s2 += x2;
    s3 += x3;
  }
  const v8f t = s0 + s1 + s2 + s3;
  float r = 0;
  for (int j = 0; j < 8; ++j) r += t[j];
  for (; i < n; ++i) r += a[i];
  return r;
}

void BM_Floor(benchmark::State& st) {
  const auto& fx = fixture(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  for (auto _ : st) {
    float s = read_all(fx.cb.lsf_rad.data(), fx.cb.lsf_rad.size()) + read_all(fx.cb.pcs.data(), fx.cb.pcs.size());
    benchmark::DoNotOptimize(s);
  }
  set_counters(st, fx.cb);
}

// The default setting's floor: what K = 256 must read: every codeword's LSFs (Eq. 5 looks at all of
// them) plus the PC rows of the 256 in the softmax (Eq. 8), here 256 rows spread over the codebook.
void BM_FloorDefault(benchmark::State& st) {
  const auto& fx = fixture(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  const int64_t n = fx.cb.n_codewords(), k = std::min<int64_t>(256, n), n_pcs = fx.cb.n_pcs;
  std::vector<int32_t> rows(static_cast<size_t>(k));
  for (int64_t i = 0; i < k; ++i) rows[static_cast<size_t>(i)] = static_cast<int32_t>((i * 7919) % n);
  for (auto _ : st) {
    float s = read_all(fx.cb.lsf_rad.data(), fx.cb.lsf_rad.size());
    for (int32_t r : rows) s += read_all(fx.cb.pcs.data() + static_cast<int64_t>(r) * n_pcs, static_cast<size_t>(n_pcs));
    benchmark::DoNotOptimize(s);
  }
  set_counters(st, fx.cb);
  st.counters["default_bytes"] = static_cast<double>(fx.cb.lsf_rad.size() * 4 + static_cast<size_t>(k * n_pcs) * 4);
}

template <int kCandidates, bool kBounded = true>
void BM_Weighter(benchmark::State& st) {
  const auto& fx = fixture(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  models::WeighterConfig cfg;
  cfg.max_candidates = kCandidates;
  cfg.bounded_search = kBounded;
  models::Weighter w;
  w.prepare(fx.cb, cfg);
  std::vector<double> pcs(14);
  const int64_t n_q = static_cast<int64_t>(fx.queries.size()) / fx.order;
  int64_t q = 0, n_cand = 0;
  for (auto _ : st) {
    const auto r = w.process(fx.queries.data() + (q++ % n_q) * fx.order, nullptr, 0, pcs.data());
    n_cand += r.n_candidates;
    benchmark::DoNotOptimize(pcs.data());
  }
  set_counters(st, fx.cb);
  st.counters["mean_candidates"] = static_cast<double>(n_cand) / static_cast<double>(st.iterations());
  st.counters["mean_collected"] = static_cast<double>(w.collected_) / static_cast<double>(st.iterations());
  st.counters["blocks_searched_share"] =
      w.searched_blocks_ ? static_cast<double>(w.kept_blocks_) / static_cast<double>(w.searched_blocks_) : 1.0;
}

void BM_WeighterPlain(benchmark::State& st) {
  const auto& fx = fixture(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  std::vector<double> pcs(14);
  const int64_t n_q = static_cast<int64_t>(fx.queries.size()) / fx.order;
  int64_t q = 0;
  for (auto _ : st) {
    models::reference_weigh(fx.cb, {}, fx.queries.data() + (q++ % n_q) * fx.order, nullptr, 0, pcs.data());
    benchmark::DoNotOptimize(pcs.data());
  }
  set_counters(st, fx.cb);
}

// A live pool worker's tick at K = 256 searched in full (bounded_search off: the frames that share
// passes): kFrames streams (weighters sharing one scratch, as in the pool), one frame each, weighed
// together (models::WeighterBatch: one pass over the codebook, tile by tile); kFrames = 1: each alone.
// The bounded search (the K = 256 default, BM_WeighterOptimised) runs alone. Per iteration: one frame
// per stream; frames_per_s counts frames.
template <int kFrames>
void BM_WeighterBatched(benchmark::State& st) {
  const auto& fx = fixture(static_cast<int>(st.range(0)), static_cast<int>(st.range(1)));
  models::WeighterConfig cfg;
  cfg.max_candidates = 256;
  cfg.bounded_search = false;
  models::WeighterScratch scratch;
  scratch.fit(fx.cb, cfg);
  std::vector<std::unique_ptr<models::Weighter>> ws;
  models::WeighterBatch batch(kFrames);
  batch.fit(fx.cb);
  for (int s = 0; s < kFrames; ++s) {
    ws.push_back(std::make_unique<models::Weighter>());
    ws.back()->prepare(fx.cb, cfg);
    ws.back()->share_scratch(&scratch);
  }
  std::vector<double> pcs(static_cast<size_t>(14 * kFrames));
  const int64_t n_q = static_cast<int64_t>(fx.queries.size()) / fx.order;
  int64_t q = 0;
  for (auto _ : st) {
    for (int s = 0; s < kFrames; ++s) {
      const double* w = fx.queries.data() + (q++ % n_q) * fx.order;
      if (kFrames == 1) ws[0]->process(w, nullptr, 0, pcs.data());
      else batch.add(ws[static_cast<size_t>(s)].get(), w, std::nan(""), &pcs[static_cast<size_t>(14 * s)]);
    }
    batch.run();
    benchmark::DoNotOptimize(pcs.data());
  }
  set_counters(st, fx.cb);
  st.counters["frames_per_s"] = benchmark::Counter(static_cast<double>(st.iterations() * kFrames), benchmark::Counter::kIsRate);
}

void codebook_args(benchmark::internal::Benchmark* b) {
  for (int order : {16, 20})
    for (int n : {1024, 4096, 16384, 65536}) b->Args({n, order});
}

BENCHMARK(BM_Floor)->Apply(codebook_args);
BENCHMARK(BM_FloorDefault)->Apply(codebook_args);
BENCHMARK(BM_Weighter<20>)->Name("BM_WeighterDefault")->Apply(codebook_args);  // K = 20, the bounded search
BENCHMARK(BM_Weighter<20, false>)->Name("BM_WeighterDefaultFull")->Apply(codebook_args);  // K = 20, every distance
BENCHMARK(BM_Weighter<256>)->Name("BM_WeighterOptimised")->Apply(codebook_args);
BENCHMARK(BM_Weighter<0>)->Name("BM_WeighterWholeSoftmax")->Apply(codebook_args);
BENCHMARK(BM_WeighterPlain)->Apply(codebook_args)->Iterations(20);
BENCHMARK(BM_WeighterBatched<1>)->Name("BM_WeighterBatched1")->Args({16384, 20});
BENCHMARK(BM_WeighterBatched<4>)->Name("BM_WeighterBatched4")->Args({16384, 20});
BENCHMARK(BM_WeighterBatched<8>)->Name("BM_WeighterBatched8")->Args({16384, 20});
BENCHMARK(BM_WeighterBatched<16>)->Name("BM_WeighterBatched16")->Args({16384, 20});

// ---- per-frame kernels (order 20, 30 ms at 16 kHz: the defaults) ----
struct Frames {
  std::vector<float> audio;
  dsp::AnalysisConfig ac;
};
const Frames& frames() {
  static const Frames f = [] {
    Frames x;
    const std::string path = data_dir() + "/stem-e2va/audio/CXYFNE10.wav";
    if (io::file_exists(path)) x.audio = io::read_audio(path, 16000);
    if (x.audio.size() < 16000) {
      std::mt19937 rng(3);
      std::normal_distribution<float> g(0, 0.1f);
      x.audio.resize(48000);
      for (float& v : x.audio) v = g(rng);
    }
    return x;
  }();
  return f;
}

void BM_LpcAutocorrLevinson(benchmark::State& st) {
  const auto& f = frames();
  const int n = f.ac.window_samples(), P = f.ac.lpc_order;
  std::vector<double> x(n), r(P + 1), a(P + 1);
  size_t off = 0;
  for (auto _ : st) {
    for (int i = 0; i < n; ++i) x[i] = f.audio[(off + i) % f.audio.size()];
    off += 267;
    for (int k = 0; k <= P; ++k) {  // autocorrelation
      double s = 0;
      for (int i = k; i < n; ++i) s += x[i] * x[i - k];
      r[k] = s;
    }
    r[0] = r[0] * 1.0001 + 1e-9;
    benchmark::DoNotOptimize(dsp::levinson_durbin(r.data(), P, a.data()));
  }
}
BENCHMARK(BM_LpcAutocorrLevinson);

void BM_LpcToLsf(benchmark::State& st) {
  const auto& f = frames();
  const auto feats = dsp::analyze_signal(f.audio, f.ac);
  // LPC polynomials of real frames, recovered by running the analyzer's steps on the audio.
  const int n = f.ac.window_samples(), P = f.ac.lpc_order;
  std::vector<std::vector<double>> polys;
  for (int64_t t = 10; t + 1 < feats.n_frames && polys.size() < 64; t += 3) {
    std::vector<double> x(n), r(P + 1), a(P + 1);
    for (int i = 0; i < n; ++i) x[i] = f.audio[(t * 267 + i) % f.audio.size()] * (0.54 - 0.46 * std::cos(2 * 3.14159265 * i / (n - 1)));
    for (int k = 0; k <= P; ++k) {
      double s = 0;
      for (int i = k; i < n; ++i) s += x[i] * x[i - k];
      r[k] = s * (k ? std::exp(-0.5 * std::pow(2 * 3.14159265 * 60.0 * k / 16000, 2)) : 1.0001);
    }
    dsp::levinson_durbin(r.data(), P, a.data());
    polys.push_back(a);
  }
  std::vector<double> lsf(P);
  size_t i = 0;
  for (auto _ : st) benchmark::DoNotOptimize(dsp::lpc_to_lsf(polys[i++ % polys.size()].data(), P, lsf.data()));
}
BENCHMARK(BM_LpcToLsf);

void BM_AnalyzeFrame(benchmark::State& st) {  // pre-emphasis, window, autocorrelation, LPC, LSF, energy
  const auto& f = frames();
  dsp::LsfAnalyzer an;
  an.prepare(f.ac);
  const int n = f.ac.window_samples() + 1;
  std::vector<double> lsf(f.ac.lpc_order);
  double e;
  size_t off = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(an.analyze(f.audio.data() + off, lsf.data(), &e));
    off = (off + 267) % (f.audio.size() - n);
  }
  st.counters["x_realtime"] = benchmark::Counter(static_cast<double>(st.iterations()) / f.ac.frame_rate_hz, benchmark::Counter::kIsRate);
}
BENCHMARK(BM_AnalyzeFrame);

void BM_CausalTriangularPush(benchmark::State& st) {
  dsp::CausalTriangular sm;
  sm.prepare(14, 100.0, 60.0);
  std::vector<double> in(14, 0.5), out(14);
  for (auto _ : st) {
    in[0] += 1e-3;
    benchmark::DoNotOptimize(sm.push(in.data(), out.data()));
  }
}
BENCHMARK(BM_CausalTriangularPush);

void BM_PointRebuild(benchmark::State& st) {  // 14 PCs -> 7 points x 3 (the STEM-E2VA model's shape)
  models::Pca pca;
  pca.n_dims = 21;
  pca.n_components = 14;
  pca.mean.assign(21, 1.0);
  pca.basis.assign(21 * 14, 0.1);
  std::vector<double> pcs(14, 0.3), pts(21);
  for (auto _ : st) {
    pcs[0] += 1e-3;
    pca.reconstruct(pcs.data(), pts.data());
    benchmark::DoNotOptimize(pts.data());
  }
}
BENCHMARK(BM_PointRebuild);

// One frame's JSON message (what `serve` sends each stream 60 times a second): 14 PCs, 7 points x 3,
// every control.
void BM_JsonFrame(benchmark::State& st) {
  engine::FrameLayout layout;
  for (const char* p : {"UL", "LL", "LC", "JW", "T1", "T2", "T3"})
    for (const char* axis : {"_x", "_y", "_z"}) layout.point_columns.push_back(std::string(p) + axis);
  layout.n_pcs = 14;
  layout.controls = true;
  for (int c = 0; c < models::kNumControls; ++c) (models::is_viseme(c) ? layout.visemes : layout.blendshapes).push_back(c);
  engine::FaceFrame f;
  f.n_pcs = 14;
  f.n_dims = 21;
  f.has_controls = true;
  for (int k = 0; k < 14; ++k) f.pcs[k] = 0.37 * k - 2.1;
  for (int d = 0; d < 21; ++d) f.points[d] = 3.1 * d - 17.3;
  for (int c = 0; c < models::kNumControls; ++c) f.controls[c] = 0.013f * c;
  for (auto _ : st) {
    ++f.index;
    f.pose_time_s = f.index / 60.0;
    benchmark::DoNotOptimize(io::json_frame(f, layout));
  }
}
BENCHMARK(BM_JsonFrame);

// One row of `synth`'s CSV (the time, 14 PCs by %.6g, 7 points x 3 by %.4f), the values of a real
// run's range (PCs of a few units, millimetres in the hundreds).
void BM_CsvRow(benchmark::State& st) {
  std::mt19937 rng(3);
  std::normal_distribution<double> pc(0.0, 1.5), mm(0.0, 80.0);
  constexpr int kRows = 1024, kPcs = 14, kDims = 21;
  std::vector<double> pcs(kRows * kPcs), points(kRows * kDims);
  for (double& v : pcs) v = pc(rng);
  for (double& v : points) v = mm(rng);
  std::string out;
  int64_t t = 0;
  for (auto _ : st) {
    const int r = static_cast<int>(t % kRows);
    if (r == 0) out.clear();
    io::append_csv_row(out, t++ / 60.0, &pcs[r * kPcs], kPcs, &points[r * kDims], kDims);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_CsvRow);
}  // namespace

// A microphone's rate to the analysis rate, 512-sample blocks of real speech as a stream takes them:
// speexdsp at quality 8 (the stream's resampler until 0.6) and dsp::Decimator, CPU per second of audio.
std::vector<float> speech_at(int rate) {
  const std::string path = data_dir() + "/stem-e2va/audio/CXYFNE11.wav";
  std::vector<float> x = io::file_exists(path) ? io::read_audio(path, 16000) : std::vector<float>(48000, 0.1f);
  return io::resample(x, 16000, rate);
}
void BM_ResampleTo16k(benchmark::State& st) {
  const int rate = static_cast<int>(st.range(0));
  const bool ours = st.range(1) == 1;
  const auto x = speech_at(rate);
  std::vector<float> out(4096);
  int err = 0;
  SpeexResamplerState* sp = ours ? nullptr : speex_resampler_init(1, rate, 16000, 8, &err);
  std::unique_ptr<dsp::Decimator> d = ours ? std::make_unique<dsp::Decimator>(rate, 16000, 512) : nullptr;
  if (sp) speex_resampler_skip_zeros(sp);
  size_t at = 0;
  int64_t samples = 0;
  for (auto _ : st) {
    const size_t n = std::min<size_t>(512, x.size() - at);
    if (d) {
      benchmark::DoNotOptimize(d->process(x.data() + at, n, out.data()));
    } else {
      spx_uint32_t in_n = static_cast<spx_uint32_t>(n), out_n = static_cast<spx_uint32_t>(out.size());
      speex_resampler_process_float(sp, 0, x.data() + at, &in_n, out.data(), &out_n);
      benchmark::DoNotOptimize(out_n);
    }
    benchmark::ClobberMemory();
    samples += static_cast<int64_t>(n);
    at = at + n >= x.size() ? 0 : at + n;
  }
  if (sp) speex_resampler_destroy(sp);
  st.counters["cpu_us_per_audio_s"] = benchmark::Counter(static_cast<double>(samples) / rate * 1e-6,
                                                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  st.SetLabel(ours ? "dsp::Decimator" : "speexdsp q8");
}
BENCHMARK(BM_ResampleTo16k)->ArgNames({"rate", "decimator"})->Args({48000, 0})->Args({48000, 1})->Args({44100, 0})->Args({44100, 1});

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  std::ifstream cpu("/proc/cpuinfo");
  std::string line;
  while (std::getline(cpu, line))
    if (line.rfind("model name", 0) == 0) {
      benchmark::AddCustomContext("cpu_model", line.substr(line.find(':') + 2));
      break;
    }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
}
