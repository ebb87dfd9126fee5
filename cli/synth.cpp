// `speechface synth`: one speech file, or a manifest of them (batch), -> PCs and face points (CSV),
// optionally the avatar controls.

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <map>
#include <mutex>
#include <thread>

#include "commands.h"
#include "common.h"
#include "io/corpus.h"
#include "io/files.h"
#include "io/frame_text.h"
#include "io/platform.h"
#include "io/temp_file.h"

namespace speechface::cli {
namespace {

struct SynthCmdFlags {
  std::string model, audio, labels, out, controls_out, controls_cfg;
  std::vector<std::string> manifests;  // batch
  std::string out_dir, shard;
  int jobs = 1;
  bool text = false, controls = false;
  SynthFlags synth;
};

// One file: analysis, synthesis, the CSV (and the controls CSV), each written atomically. `say` gets
// the notes (stderr for one file; nothing per file in a batch). cal: the model's control calibration.
void synth_one(const models::Model& model, const std::string& model_name, const std::string& audio, const std::string& labels_path,
               const models::SynthConfig& cfg, const std::string& out, const std::string& controls_out,
               const models::ControlsConfig& cc, const models::ControlCalibration* cal, const io::Note& say) {
  const auto features = io::analyze_audio_file(audio, model.analysis, say);
  models::Labels labels;
  if (!labels_path.empty()) {
    if (!model.has_labels())
      throw std::runtime_error("--labels: " + model_name + " was trained without labels (text-free only)");
    labels = io::load_labels_checked(labels_path, features.n_frames / model.analysis.frame_rate_hz);
  }
  const auto r = models::synthesize(model, features, labels_path.empty() ? nullptr : &labels, cfg);
  if ((cfg.smoother == dsp::SmootherKind::kCausalTriangular || cfg.smoother == dsp::SmootherKind::kHeldTriangular) && say)
    say(std::string("synth: ") + dsp::smoother_name(cfg.smoother) + " smoother delay " + std::to_string(r.delay_frames) + " frames (" +
        fmt(1000.0 * r.delay_frames / model.analysis.frame_rate_hz, "%.1f") + " ms), compensated in time_s");
  io::AtomicFile file(out);
  auto& os = file.stream();
  os << io::csv_header(model.point_columns, r.n_pcs);
  std::string rows;  // written 64 KiB at a time
  for (int64_t t = 0; t < r.n_frames; ++t) {
    io::append_csv_row(rows, t / model.analysis.frame_rate_hz, &r.pcs[t * r.n_pcs], r.n_pcs, &r.points[t * r.n_dims], r.n_dims);
    if (rows.size() >= 65536 || t + 1 == r.n_frames) {
      os.write(rows.data(), static_cast<std::streamsize>(rows.size()));
      rows.clear();
    }
  }
  if (!controls_out.empty()) {  // offline controls, one row per 60 Hz frame (the live frames' bs_/vis_ columns)
    const auto layout = engine::make_frame_layout(model.point_columns, r.n_pcs, *cal, cc);
    const auto ctl = models::compute_controls(*cal, cc, model.analysis.frame_rate_hz, -45.0, r.points.data(), r.n_dims,
                                                  features.energy_db.data(), r.n_frames);
    io::AtomicFile cf(controls_out);
    cf.stream() << "time_s" << io::csv_controls_header(layout) << "\n";
    for (int64_t t = 0; t < r.n_frames; ++t)
      cf.stream() << io::format_number(t / model.analysis.frame_rate_hz, "%.6f")
                  << io::csv_controls(layout, &ctl[static_cast<size_t>(t) * models::kNumControls]) << "\n";
    cf.commit();
    if (say) say("synth: wrote " + std::to_string(r.n_frames) + " control rows to " + controls_out);
  }
  file.commit();
  if (say) say("synth: wrote " + std::to_string(r.n_frames) + " frames to " + out);
}

int cmd_synth(const std::string& model_path, const std::string& audio, const std::string& labels_path,
              SynthFlags& sfl, const std::string& out, const std::string& controls_out, const std::string& controls_cfg) {
  auto cfg = sfl.resolve();
  const auto& model = load_model_or_builtin(model_path);
  const std::string model_name = model_path.empty() ? "the built-in model" : "model " + model_path;
  const auto cc = controls_config(controls_cfg, false);
  models::ControlCalibration cal;
  if (!controls_out.empty()) {
    cal = models::calibrate_controls(model);
    note("synth: controls: " + models::describe_support(cal));
  }
  synth_one(model, model_name, audio, labels_path, cfg, out, controls_out, cc, &cal, note);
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
  {
    std::error_code ec;
    std::filesystem::create_directory(io::platform::native_path(out_dir), ec);
    if (!std::filesystem::is_directory(io::platform::native_path(out_dir)))
      throw std::runtime_error(out_dir + ": cannot create the output directory" + (ec ? ": " + ec.message() : std::string()));
  }
  const auto& model = load_model_or_builtin(model_path);
  const std::string model_name = model_path.empty() ? "the built-in model" : "model " + model_path;
  if (text && !model.has_labels()) throw std::runtime_error("--text: " + model_name + " was trained without labels");
  std::vector<io::ManifestRow> rows;
  for (const auto& m : manifests) {
    auto r = io::read_manifest(m, /*need_trajectory=*/false);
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
  const auto cc = controls_config(controls_cfg, false);
  models::ControlCalibration cal;
  if (controls) cal = models::calibrate_controls(model);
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
        synth_one(model, model_name, row.audio, text ? row.labels : std::string(), cfg, out,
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

}  // namespace

Subcommand add_synth(CLI::App& app) {
  auto f = std::make_shared<SynthCmdFlags>();
  auto* synth = app.add_subcommand("synth", "synthesize PCs and face points for a speech file");
  synth->add_option("--model", f->model, "model file (default: the built-in model, as live, serve and demo)");
  synth->add_option("--audio", f->audio, "speech file (any rate/format libsndfile reads)");
  synth->add_option("--labels", f->labels, "phone labels 'start_s end_s label' (text-assisted)");
  synth->add_option("--out", f->out, "CSV to write");
  synth->add_option("--manifest", f->manifests, "batch: manifest TSV (utt, audio[, labels]; repeatable) instead of --audio");
  synth->add_option("--out-dir", f->out_dir, "batch: write <utt>.csv here");
  synth->add_option("--jobs", f->jobs, "batch: files at once (0 = one per core)")->capture_default_str()->check(CLI::Range(0, 1024));
  synth->add_option("--shard", f->shard, "batch: only rows i, i+N, ... (i/N: a Slurm array or Kubernetes Indexed Job index)");
  synth->add_flag("--text", f->text, "batch: use the manifest's labels (text-assisted)");
  synth->add_flag("--controls", f->controls, "batch: also write <utt>.controls.csv");
  synth->add_option("--controls-out", f->controls_out, "also write the avatar controls (time_s, bs_<ARKit>, vis_<VRM1>) per frame to this CSV");
  synth->add_option("--controls-config", f->controls_cfg, "JSON: per-control gain, smoothing_ms, rename");
  f->synth.add(synth);
  return {synth, [f] {
            offline_memory();
            if (!f->manifests.empty()) {
              if (!f->audio.empty() || !f->out.empty()) throw std::invalid_argument("synth: --manifest (batch) or --audio/--out (one file), not both");
              return cmd_synth_batch(f->model, f->manifests, f->out_dir, f->jobs, f->shard, f->text, f->controls, f->controls_cfg, f->synth);
            }
            if (f->audio.empty() || f->out.empty()) throw std::invalid_argument("synth: --audio and --out are required (or --manifest and --out-dir)");
            return cmd_synth(f->model, f->audio, f->labels, f->synth, f->out, f->controls_out, f->controls_cfg);
          }};
}

}  // namespace speechface::cli
