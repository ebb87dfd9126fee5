#include "trainer.h"
#include "weighter.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>
#include <numeric>
#include <stdexcept>

namespace speechface::models {

namespace {

// Per-utterance normalised poses of the valid frames (n_valid x dim), pooled mean added back.
struct PoseData {
  std::vector<Eigen::MatrixXd> per_utt;  // n_frames x dim (rows of invalid frames unspecified)
  Eigen::VectorXd pooled_mean;
};

PoseData normalise(const std::vector<TrainUtterance>& corpus, int dim, const std::string& mode) {
  PoseData pd;
  pd.pooled_mean = Eigen::VectorXd::Zero(dim);
  int64_t n_total = 0;
  std::vector<Eigen::VectorXd> means;
  for (const auto& u : corpus) {
    const auto& tr = u.trajectory;
    Eigen::MatrixXd m = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
        tr.values.data(), tr.n_frames, dim);
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(dim);
    int64_t n = 0;
    for (int64_t t = 0; t < tr.n_frames; ++t)
      if (tr.valid[t]) {
        mean += m.row(t).transpose();
        ++n;
      }
    if (n) mean /= static_cast<double>(n);
    pd.pooled_mean += mean * static_cast<double>(n);
    n_total += n;
    means.push_back(mean);
    pd.per_utt.push_back(std::move(m));
  }
  pd.pooled_mean /= static_cast<double>(std::max<int64_t>(n_total, 1));
  if (mode == "utterance") {
    // Sensor placement differs between speakers and sessions: remove each utterance's mean pose so
    // that codewords pooled over sessions describe movement, not placement.
    for (size_t i = 0; i < corpus.size(); ++i)
      pd.per_utt[i].rowwise() += (pd.pooled_mean - means[i]).transpose();
  }
  return pd;
}

}  // namespace

Model train(const std::vector<TrainUtterance>& corpus, const std::vector<std::string>& point_columns,
            const dsp::AnalysisConfig& analysis, const TrainConfig& config, const Progress& progress) {
  auto say = [&](const std::string& s) { if (progress) progress(s); };
  if (corpus.empty()) throw std::invalid_argument("training corpus is empty");
  if (config.normalisation != "utterance" && config.normalisation != "none")
    throw std::invalid_argument("--normalise must be 'utterance' or 'none', got '" + config.normalisation + "'");
  if (config.auto_segment_frames < 1) throw std::invalid_argument("--segment-frames must be >= 1");
  const int dim = static_cast<int>(point_columns.size());
  const int order = analysis.lpc_order;
  for (const auto& u : corpus) {
    if (u.trajectory.dim != dim || u.trajectory.n_frames != u.features.n_frames || u.features.order != order)
      throw std::invalid_argument(u.name + ": trajectory and audio features are inconsistent");
  }

  // --- PCA of all coordinates of all points (Karhunen-Loeve) ---
  PoseData pd = normalise(corpus, dim, config.normalisation);
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(dim, dim);
  int64_t n_valid = 0;
  for (size_t i = 0; i < corpus.size(); ++i) {
    const auto& tr = corpus[i].trajectory;
    for (int64_t t = 0; t < tr.n_frames; ++t) {
      if (!tr.valid[t]) continue;
      const Eigen::VectorXd x = pd.per_utt[i].row(t).transpose() - pd.pooled_mean;
      cov.noalias() += x * x.transpose();
      ++n_valid;
    }
  }
  if (n_valid < 2) throw std::invalid_argument("training corpus has fewer than 2 frames with tracked points");
  cov /= static_cast<double>(n_valid - 1);
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  const Eigen::VectorXd evals = eig.eigenvalues().reverse().cwiseMax(0.0);
  const Eigen::MatrixXd evecs = eig.eigenvectors().rowwise().reverse();
  const double total = std::max(evals.sum(), 1e-300);
  int k_keep = 0;
  double acc = 0.0;
  while (k_keep < dim && acc / total < config.pca_variance - 1e-12) acc += evals[k_keep++];
  k_keep = std::max(k_keep, 1);
  if (config.max_components > 0) k_keep = std::min(k_keep, config.max_components);
  Model model;
  model.analysis = analysis;
  model.point_columns = point_columns;
  model.nu = config.nu;
  model.pca.n_dims = dim;
  model.pca.n_components = k_keep;
  model.pca.mean.assign(pd.pooled_mean.data(), pd.pooled_mean.data() + dim);
  model.pca.basis.resize(static_cast<size_t>(dim) * k_keep);
  for (int d = 0; d < dim; ++d)
    for (int k = 0; k < k_keep; ++k) {
      // Sign convention: largest-magnitude loading positive (deterministic across runs).
      Eigen::Index imax;
      evecs.col(k).cwiseAbs().maxCoeff(&imax);
      const double sign = evecs(imax, k) < 0 ? -1.0 : 1.0;
      model.pca.basis[static_cast<size_t>(d) * k_keep + k] = sign * evecs(d, k);
    }
  model.pca.eigenvalues.assign(evals.data(), evals.data() + k_keep);
  model.pca.explained_variance = evals.head(k_keep).sum() / total;
  say("pca: " + std::to_string(k_keep) + " of " + std::to_string(dim) + " components, " +
      std::to_string(model.pca.explained_variance * 100.0).substr(0, 5) + "% of variance");

  // --- Segments and codewords ---
  const bool labelled = std::all_of(corpus.begin(), corpus.end(), [](const TrainUtterance& u) { return !u.labels.empty(); });
  const bool any_labels = std::any_of(corpus.begin(), corpus.end(), [](const TrainUtterance& u) { return !u.labels.empty(); });
  if (any_labels && !labelled) say("note: some utterances have no labels: training without labels (automatic segments)");
  std::map<std::string, int> phone_id;
  if (labelled) {
    for (const auto& u : corpus)
      for (const auto& p : u.labels.phone) phone_id.emplace(canonical_phone(p), 0);
    int id = 0;
    for (auto& [name, pid] : phone_id) {
      pid = id++;
      model.phones.push_back(name);
    }
  }
  auto& cb = model.codebook;
  cb.lsf_order = order;
  cb.n_pcs = k_keep;
  std::vector<double> pc(k_keep);
  std::vector<int64_t> phone_count(model.phones.size(), 0);
  std::vector<Eigen::VectorXd> phone_sum(model.phones.size(), Eigen::VectorXd::Zero(k_keep));
  const double fr = analysis.frame_rate_hz;

  // The energy term: every utterance must carry its LPC frame energies (analyze_signal gives them).
  bool with_energy = config.energy;
  for (const auto& u : corpus) with_energy = with_energy && static_cast<int64_t>(u.features.lpc_energy_db.size()) == u.features.n_frames;
  double e_max = 0.0;  // the current utterance's loudest LPC frame (dB): e_c = (E_c - e_max) / 10
  auto add_segment = [&](const TrainUtterance& u, const Eigen::MatrixXd& poses, int64_t f0, int64_t f1,
                         const ContextPhone* ctx) {
    // Segment spans frames [f0, f1). Codeword i sits at the centre of the i-th fifth; its PC vector is
    // the mean PC vector over the valid frames of that fifth ("average principal component vector").
    const double len = static_cast<double>(f1 - f0);
    const int32_t seg = static_cast<int32_t>(labelled ? model.contexts.size() : cb.segment_of.empty() ? 0 : cb.segment_of.back() + 1);
    int n_added = 0;
    for (int i = 0; i < kCodewordsPerSegment; ++i) {
      const int64_t a = f0 + static_cast<int64_t>(std::floor(len * i / kCodewordsPerSegment));
      const int64_t b = std::max(a + 1, f0 + static_cast<int64_t>(std::floor(len * (i + 1) / kCodewordsPerSegment)));
      const int64_t c = std::min<int64_t>(f0 + static_cast<int64_t>(std::floor(len * (i + 0.5) / kCodewordsPerSegment)), f1 - 1);
      if (c < 0 || c >= u.features.n_frames || !u.trajectory.valid[c]) continue;
      Eigen::VectorXd mean_pc = Eigen::VectorXd::Zero(k_keep);
      int n = 0;
      for (int64_t t = a; t < b && t < u.trajectory.n_frames; ++t) {
        if (!u.trajectory.valid[t]) continue;
        const Eigen::VectorXd x = poses.row(t).transpose();
        model.pca.project(x.data(), pc.data());
        mean_pc += Eigen::Map<Eigen::VectorXd>(pc.data(), k_keep);
        ++n;
      }
      mean_pc /= n;
      const double* l = u.features.lsf(c);
      for (int k = 0; k < order; ++k) cb.lsf_rad.push_back(static_cast<float>(l[k]));
      for (int k = 0; k < k_keep; ++k) cb.pcs.push_back(static_cast<float>(mean_pc[k]));
      cb.segment_of.push_back(seg);
      if (with_energy) cb.energy.push_back(static_cast<float>(energy_norm(u.features.lpc_energy_db[c], e_max)));
      if (ctx) {
        phone_sum[(*ctx)[kContext]] += mean_pc;
        ++phone_count[(*ctx)[kContext]];
      }
      ++n_added;
    }
    if (ctx && n_added) model.contexts.push_back(*ctx);
    else if (ctx && !n_added) {}  // nothing tracked in this phone: no context entry
  };

  int64_t n_frames_total = 0;
  double e_max_sum = 0.0;
  for (size_t ui = 0; ui < corpus.size(); ++ui) {
    const auto& u = corpus[ui];
    n_frames_total += u.features.n_frames;
    if (with_energy) {
      e_max = loudest_db(u.features.lpc_energy_db);
      e_max_sum += e_max;
    }
    if (labelled) {
      const auto& L = u.labels;
      const int n_lab = static_cast<int>(L.phone.size());
      for (int j = 0; j < n_lab; ++j) {
        ContextPhone ctx;
        for (int o = -kContext; o <= kContext; ++o) {
          const int q = j + o;
          ctx[o + kContext] = (q >= 0 && q < n_lab) ? phone_id.at(canonical_phone(L.phone[q])) : kNoPhone;
        }
        const int64_t f0 = std::max<int64_t>(0, static_cast<int64_t>(std::ceil(L.start_s[j] * fr - 1e-9)));
        int64_t f1 = std::min<int64_t>(u.features.n_frames, static_cast<int64_t>(std::ceil(L.end_s[j] * fr - 1e-9)));
        if (f1 <= f0) f1 = std::min<int64_t>(f0 + 1, u.features.n_frames);  // phone shorter than a frame
        if (f0 >= u.features.n_frames) continue;
        add_segment(u, pd.per_utt[ui], f0, f1, &ctx);
      }
    } else {
      const int S = config.auto_segment_frames;
      for (int64_t f0 = 0; f0 < u.features.n_frames; f0 += S)
        add_segment(u, pd.per_utt[ui], f0, std::min<int64_t>(f0 + S, u.features.n_frames), nullptr);
    }
  }
  if (cb.n_codewords() == 0) throw std::invalid_argument("training produced no codewords (no tracked frames)");
  model.info.normalisation = config.normalisation;
  model.info.segmentation = labelled ? "labels" : "fixed-" + std::to_string(config.auto_segment_frames);
  model.info.n_utterances = static_cast<int64_t>(corpus.size());
  model.info.n_frames = n_frames_total;
  if (with_energy) model.energy_ref_db = e_max_sum / static_cast<double>(corpus.size());  // P: the live E_ref floor
  say("codebook: " + std::to_string(cb.n_codewords()) + " codewords in " +
      std::to_string(labelled ? model.contexts.size() : static_cast<size_t>(cb.segment_of.back() + 1)) +
      (labelled ? " labelled phones" : " automatic segments"));

  // --- Visual phoneme similarity (Eq. 1-3) ---
  if (labelled) {
    const int K = static_cast<int>(model.phones.size());
    std::vector<Eigen::VectorXd> m(K);  // Eq. 1
    for (int k = 0; k < K; ++k) m[k] = phone_count[k] ? Eigen::VectorXd(phone_sum[k] / phone_count[k]) : Eigen::VectorXd::Zero(k_keep);
    Eigen::MatrixXd D(K, K);  // Eq. 2
    for (int i = 0; i < K; ++i)
      for (int k = 0; k < K; ++k) D(i, k) = (m[i] - m[k]).norm();
    // Distances are in mm of PC space; dividing by the largest makes nu = 10 span e^-10..1 as in
    // the paper's Table 1 whatever the units of the recording.
    const double d_max = std::max(D.maxCoeff(), 1e-12);
    model.similarity.resize(static_cast<size_t>(K) * K);
    for (int i = 0; i < K; ++i)
      for (int k = 0; k < K; ++k) {
        const bool seen = phone_count[i] && phone_count[k];
        model.similarity[static_cast<size_t>(i) * K + k] = i == k ? 1.0 : seen ? std::exp(-config.nu * D(i, k) / d_max) : 0.0;  // Eq. 3
      }
    say("similarity: " + std::to_string(K) + " phones");
  }
  model.codebook.build_search_layout();
  return model;
}

std::vector<SimilarityRow> similarity_table(const Model& model, int n_closest) {
  std::vector<SimilarityRow> rows;
  const int K = static_cast<int>(model.phones.size());
  for (int i = 0; i < K; ++i) {
    std::vector<int> order;
    for (int k = 0; k < K; ++k) if (k != i) order.push_back(k);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
      return model.similarity[static_cast<size_t>(i) * K + a] > model.similarity[static_cast<size_t>(i) * K + b];
    });
    SimilarityRow row{model.phones[i], {}};
    for (int j = 0; j < n_closest && j < static_cast<int>(order.size()); ++j)
      row.closest.emplace_back(model.phones[order[j]], model.similarity[static_cast<size_t>(i) * K + order[j]]);
    rows.push_back(row);
  }
  return rows;
}

}  // namespace speechface::models
