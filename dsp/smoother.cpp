#include "smoother.h"

#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace speechface::dsp {

SmootherKind parse_smoother(const std::string& name) {
  if (name == "none") return SmootherKind::kNone;
  if (name == "triangular") return SmootherKind::kTriangular;
  if (name == "causal-triangular") return SmootherKind::kCausalTriangular;
  if (name == "held-triangular") return SmootherKind::kHeldTriangular;
  if (name == "spline") return SmootherKind::kSpline;
  throw std::invalid_argument("unknown smoother '" + name +
                              "': expected triangular, causal-triangular, held-triangular, spline or none");
}

const char* smoother_name(SmootherKind kind) {
  switch (kind) {
    case SmootherKind::kNone: return "none";
    case SmootherKind::kTriangular: return "triangular";
    case SmootherKind::kCausalTriangular: return "causal-triangular";
    case SmootherKind::kHeldTriangular: return "held-triangular";
    case SmootherKind::kSpline: return "spline";
  }
  return "?";
}

int triangle_delay_frames(double window_ms, double frame_rate_hz) {
  // A triangle of total length T reaches zero at +-T/2; frames strictly inside carry weight.
  const double half_frames = window_ms / 2.0 * frame_rate_hz / 1000.0;
  return std::max(0, static_cast<int>(std::ceil(half_frames - 1e-9)) - 1);
}

std::vector<double> triangle_weights(double window_ms, double frame_rate_hz) {
  const int half = triangle_delay_frames(window_ms, frame_rate_hz);
  const double half_frames = window_ms / 2.0 * frame_rate_hz / 1000.0;
  std::vector<double> w(2 * half + 1);
  for (int j = -half; j <= half; ++j) w[j + half] = 1.0 - std::fabs(j) / half_frames;
  return w;
}

void smooth_triangular(std::vector<double>& traj, int dim, double window_ms, double frame_rate_hz) {
  const auto w = triangle_weights(window_ms, frame_rate_hz);
  const int half = static_cast<int>(w.size() / 2);
  const int64_t n = static_cast<int64_t>(traj.size()) / dim;
  std::vector<double> out(traj.size(), 0.0);
  for (int64_t t = 0; t < n; ++t) {
    double wsum = 0.0;
    for (int j = -half; j <= half; ++j) {
      const int64_t s = t + j;
      if (s < 0 || s >= n) continue;
      wsum += w[j + half];
      for (int d = 0; d < dim; ++d) out[t * dim + d] += w[j + half] * traj[s * dim + d];
    }
    for (int d = 0; d < dim; ++d) out[t * dim + d] /= wsum;
  }
  traj.swap(out);
}

namespace {
// Uniform cubic B-spline basis value at local parameter u in [0,1) for the 4 active functions.
inline void bspline_basis(double u, double b[4]) {
  const double u2 = u * u, u3 = u2 * u;
  b[0] = (1 - 3 * u + 3 * u2 - u3) / 6.0;
  b[1] = (4 - 6 * u2 + 3 * u3) / 6.0;
  b[2] = (1 + 3 * u + 3 * u2 - 3 * u3) / 6.0;
  b[3] = u3 / 6.0;
}
}  // namespace

void smooth_spline(std::vector<double>& traj, int dim, double knot_spacing_ms, double frame_rate_hz) {
  const int64_t n = static_cast<int64_t>(traj.size()) / dim;
  const double spacing = knot_spacing_ms * frame_rate_hz / 1000.0;  // frames per knot interval
  if (n < 4 || spacing <= 1.0) return;
  const int n_intervals = std::max(1, static_cast<int>(std::ceil((n - 1) / spacing)));
  const int n_basis = n_intervals + 3;
  const double step = (n - 1) / static_cast<double>(n_intervals);
  // Normal equations (B^T B + tiny ridge) c = B^T y, banded (bandwidth 3), solved sparse.
  std::vector<Eigen::Triplet<double>> trip;
  trip.reserve(static_cast<size_t>(n) * 16);
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(n_basis, dim);
  std::vector<int> first(n);
  std::vector<double> basis(static_cast<size_t>(n) * 4);
  for (int64_t t = 0; t < n; ++t) {
    const double s = t / step;
    int i = std::min(static_cast<int>(s), n_intervals - 1);
    bspline_basis(s - i, &basis[t * 4]);
    first[t] = i;
    for (int a = 0; a < 4; ++a) {
      for (int b = 0; b < 4; ++b) trip.emplace_back(i + a, i + b, basis[t * 4 + a] * basis[t * 4 + b]);
      for (int d = 0; d < dim; ++d) rhs(i + a, d) += basis[t * 4 + a] * traj[t * dim + d];
    }
  }
  for (int k = 0; k < n_basis; ++k) trip.emplace_back(k, k, 1e-9);  // keeps end knots determined
  Eigen::SparseMatrix<double> normal(n_basis, n_basis);
  normal.setFromTriplets(trip.begin(), trip.end());
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(normal);
  if (solver.info() != Eigen::Success) return;  // deterministic fallback: leave unsmoothed
  const Eigen::MatrixXd coef = solver.solve(rhs);
  for (int64_t t = 0; t < n; ++t) {
    for (int d = 0; d < dim; ++d) {
      double v = 0.0;
      for (int a = 0; a < 4; ++a) v += basis[t * 4 + a] * coef(first[t] + a, d);
      traj[t * dim + d] = v;
    }
  }
}

void CausalTriangular::prepare(int dim, double window_ms, double frame_rate_hz, bool held) {
  dim_ = dim;
  weights_ = triangle_weights(window_ms, frame_rate_hz);
  half_ = static_cast<int>(weights_.size() / 2);
  held_ = held && half_ > 0 ? 1 : 0;
  ring_.assign(weights_.size() * dim, 0.0);
  reset();
}

void CausalTriangular::reset() noexcept {
  n_in_ = 0;
  next_pose_ = 0;
}

void CausalTriangular::emit(int64_t pose, double* out) const noexcept {
  const int64_t len = static_cast<int64_t>(weights_.size());
  for (int d = 0; d < dim_; ++d) out[d] = 0.0;
  double wsum = 0.0;
  for (int j = -half_; j <= half_; ++j) {
    int64_t s = pose + j;
    if (s >= n_in_ && held_) s = n_in_ - 1;  // not analysed yet (or past the end): the newest held
    if (s < 0 || s >= n_in_) continue;
    const double w = weights_[j + half_];
    const double* row = &ring_[(s % len) * dim_];
    wsum += w;
    for (int d = 0; d < dim_; ++d) out[d] += w * row[d];
  }
  for (int d = 0; d < dim_; ++d) out[d] /= wsum;
}

bool CausalTriangular::push(const double* in, double* out) noexcept {
  const int64_t len = static_cast<int64_t>(weights_.size());
  double* row = &ring_[(n_in_ % len) * dim_];
  for (int d = 0; d < dim_; ++d) row[d] = in[d];
  ++n_in_;
  if (n_in_ - 1 < delay()) return false;
  emit(next_pose_++, out);
  return true;
}

bool CausalTriangular::flush(double* out) noexcept {
  if (next_pose_ >= n_in_) return false;
  emit(next_pose_++, out);
  return true;
}

}  // namespace speechface::dsp
