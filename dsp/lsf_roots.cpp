// The LSF root finder (lpc_to_lsf, analysis.h): the roots of the symmetric and antisymmetric
// polynomials P and Q of A(z), as Chebyshev series in x = cos(omega), bracketed on a grid (or near
// the previous frame's roots) and refined by the Illinois variant of regula falsi.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <vector>

#include "analysis.h"
#include "kernels.h"

namespace speechface::dsp {
namespace {

constexpr int kLsfGridPoints = 1024;   // fine root search grid in omega: pi/1024 = 3 mrad resolution
constexpr int kCoarseStride = 4;       // first pass on every 4th point (12 mrad); the fine grid only
                                       // when it misses roots (two in one coarse cell)
constexpr int kRefineSteps = 60;       // cap on Illinois steps per root (typically 5-8)

// Grid of x = cos(omega), omega uniform on [0, pi], shared by every analyzer (read-only). Built at
// program start, not on first use: the first analysed frame must not allocate (found by the
// live pipeline's allocation test).
std::vector<double> make_cos_grid() {
  std::vector<double> g(kLsfGridPoints + 1);
  for (int i = 0; i <= kLsfGridPoints; ++i) g[i] = std::cos(kPi * i / kLsfGridPoints);
  return g;
}
const std::vector<double> g_cos_grid = make_cos_grid();
const double* cos_grid() { return g_cos_grid.data(); }

// Clenshaw evaluation of sum_{m=0}^{n_terms-1} c[m] T_m(x).
inline double chebyshev(const double* c, int n_terms, double x) noexcept {
  double b1 = 0.0, b2 = 0.0;
  for (int m = n_terms - 1; m >= 1; --m) {
    const double b0 = 2.0 * x * b1 + (c[m] - b2);
    b2 = b1;
    b1 = b0;
  }
  return x * b1 - b2 + c[0];
}

// One Chebyshev series at several points: f[j] = sum_m c[m] T_m(x[j]), j < count.
struct SeriesAt {
  const double* c;
  int n_terms;
  const double* x;
  double* f;
  int count;
};

// Clenshaw for one or two series (P's and Q's points in one pass); each point's arithmetic is
// chebyshev()'s, so the same bits at any vector width (x86-64-v4: contraction off).
#ifdef SF_DSP_WIDE
__attribute__((target_clones("arch=x86-64-v4", "avx2", "default"), optimize("fp-contract=off")))
#endif
void chebyshev_many(const SeriesAt* s, int n_series) noexcept {
  constexpr int kMax = 2 * (kMaxLpcOrder + 2);  // points a series (the callers' most: 2m + 1, a chunk)
  double b1[2][kMax], b2[2][kMax];
  int count[2] = {0, 0}, top = 0;
  n_series = std::min(n_series, 2);
  for (int q = 0; q < n_series; ++q) {
    top = std::max(top, s[q].n_terms);
    count[q] = std::clamp(s[q].count, 0, kMax);
    for (int j = 0; j < count[q]; ++j) b1[q][j] = b2[q][j] = 0.0;
  }
  for (int m = top - 1; m >= 1; --m) {
    for (int q = 0; q < n_series; ++q) {
      if (m >= s[q].n_terms) continue;
      const double cm = s[q].c[m];
      const double* x = s[q].x;
      double* p1 = b1[q];
      double* p2 = b2[q];
      for (int j = 0; j < count[q]; ++j) {
        const double b0 = 2.0 * x[j] * p1[j] + (cm - p2[j]);
        p2[j] = p1[j];
        p1[j] = b0;
      }
    }
  }
  for (int q = 0; q < n_series; ++q)
    for (int j = 0; j < count[q]; ++j) s[q].f[j] = s[q].x[j] * b1[q][j] - b2[q][j] + s[q].c[0];
}

// A bracket [a, b] of one root, f(a) and f(b) of opposite signs (neither zero).
struct Bracket {
  double a, fa, b, fb;
};

// One series' brackets to refine, and where its roots go (x_out[j] for br[j]).
struct RootJob {
  const double* c;
  int n_terms;
  Bracket* br;
  int n;
  double* x_out;
};

// The Illinois variant of regula falsi (superlinear, keeps the bracket) on each bracket, to
// |b - a| < 1e-14 or an exact zero, capped at kRefineSteps. All brackets of one or two series step
// together, W to a vector, branch-free (which end moves is data: the branches mispredicted): a
// bracket that has closed keeps its state while the others go on, so each is refined exactly as it
// would be alone, at any width. Every operation is a multiply, an add, a divide or a compare, never
// fused (as in chebyshev(): the same bits). Selects are bit operations on comparison masks: a vector
// ?: on a 64-bit mask tests it against zero, a compare SSE2 lacks (emulated, it slowed the plain
// x86-64 build).
template <int W>
constexpr int kMaxGroups = (2 * (kMaxLpcOrder + 2) + W - 1) / W;
constexpr int kMaxTerms = kMaxLpcOrder / 2 + 2;
// Lane l = W g + i holds bracket `index[l]` of job `job_of[l]`; the lanes past the last are idle.
// NG > 0: exactly NG groups, a number known when compiled, so that the state lives in registers (with
// a run-time count it lived in memory, and each Clenshaw step waited on a store and a load); NG = 0:
// any number.
template <int W, int NG>
SF_DSP_INLINE inline void refine_lanes(const RootJob* jobs, const int* job_of, const int* index, int n_lanes,
                                       int n_terms) noexcept {
  using vd = typename DoubleLanes<W>::D;
  using vl = typename DoubleLanes<W>::L;
  constexpr int kG = NG > 0 ? NG : kMaxGroups<W>;
  const int n_groups = NG > 0 ? NG : (n_lanes + W - 1) / W;
  vd a[kG], fa[kG], b[kG], fb[kG], root[kG];
  vd coef[kMaxTerms][kG];  // each lane's series; zero above its degree (adds nothing)
  vl live[kG];
  vd side[kG];
  for (int g = 0; g < n_groups; ++g) {
    for (int i = 0; i < W; ++i) {
      const int l = W * g + i;
      const bool used = l < n_lanes;
      const RootJob& jb = jobs[used ? job_of[l] : 0];
      const Bracket& br = jb.br[used ? index[l] : 0];
      a[g][i] = br.a, fa[g][i] = br.fa, b[g][i] = br.b, fb[g][i] = br.fb, root[g][i] = 0.0;
      live[g][i] = used ? -1 : 0;
      side[g][i] = 0.0;
      for (int m = 0; m < n_terms; ++m) coef[m][g][i] = used && m < jb.n_terms ? jb.c[m] : 0.0;
    }
  }
  const vl abs_mask = vl{} + 0x7fffffffffffffffLL;
  // m ? x : y lane by lane for a comparison's mask m (all ones or zero) as bit operations.
  auto sel = [](vl m, vd x, vd y) {
    return reinterpret_cast<vd>((m & reinterpret_cast<vl>(x)) | (~m & reinterpret_cast<vl>(y)));
  };
  vd xm[kG];
  for (int it = 0; it < kRefineSteps; ++it) {
    vl any = vl{};
    for (int g = 0; g < n_groups; ++g) {
      const vd width = reinterpret_cast<vd>(reinterpret_cast<vl>(b[g] - a[g]) & abs_mask);
      const vl open = live[g] & (width > 1e-14);
      root[g] = sel(live[g] & ~open, 0.5 * (a[g] + b[g]), root[g]);  // closed now
      live[g] = open;
      any |= open;
      xm[g] = (a[g] * fb[g] - b[g] * fa[g]) / (fb[g] - fa[g]);
    }
    bool more = false;
    for (int i = 0; i < W; ++i) more |= any[i] != 0;
    if (!more) break;
    // Clenshaw (chebyshev()'s arithmetic) at every lane's xm.
    vd b1[kG], b2[kG];
    for (int g = 0; g < n_groups; ++g) b1[g] = b2[g] = vd{};
    for (int m = n_terms - 1; m >= 1; --m) {
      for (int g = 0; g < n_groups; ++g) {
        const vd b0 = 2.0 * xm[g] * b1[g] + (coef[m][g] - b2[g]);
        b2[g] = b1[g];
        b1[g] = b0;
      }
    }
    for (int g = 0; g < n_groups; ++g) {
      const vd fm = xm[g] * b1[g] - b2[g] + coef[0][g];
      const vl zero = live[g] & (fm == 0.0);
      root[g] = sel(zero, xm[g], root[g]);  // an exact zero: done
      const vl step = live[g] & ~zero;
      // Root in [a, m] (left) or [m, b]; Illinois halves the end that stays twice running (side:
      // -1 after a left step, +1 after a right one).
      const vl left = ~((fm < 0.0) ^ (fb[g] < 0.0));
      const vd new_fa = sel(left, sel(side[g] == -1.0, 0.5 * fa[g], fa[g]), fm);
      const vd new_fb = sel(left, fm, sel(side[g] == 1.0, 0.5 * fb[g], fb[g]));
      a[g] = sel(step & ~left, xm[g], a[g]);
      b[g] = sel(step & left, xm[g], b[g]);
      fa[g] = sel(step, new_fa, fa[g]);
      fb[g] = sel(step, new_fb, fb[g]);
      side[g] = sel(step, sel(left, vd{} - 1.0, vd{} + 1.0), side[g]);
      live[g] = step;
    }
  }
  for (int g = 0; g < n_groups; ++g) root[g] = sel(live[g], 0.5 * (a[g] + b[g]), root[g]);  // capped
  for (int l = 0; l < n_lanes; ++l) jobs[job_of[l]].x_out[index[l]] = root[l / W][l % W];
}
// refine_lanes for n_groups: a fixed count up to the default order's (20 roots), else any.
template <int W, int NG = 1>
SF_DSP_INLINE inline void refine_groups(int n_groups, const RootJob* jobs, const int* job_of, const int* index,
                                        int n_lanes, int n_terms) noexcept {
  constexpr int kFixed = (20 + W - 1) / W;
  if constexpr (NG <= kFixed) {
    if (n_groups == NG) return refine_lanes<W, NG>(jobs, job_of, index, n_lanes, n_terms);
    return refine_groups<W, NG + 1>(n_groups, jobs, job_of, index, n_lanes, n_terms);
  } else {
    return refine_lanes<W, 0>(jobs, job_of, index, n_lanes, n_terms);
  }
}
template <int W>
SF_DSP_INLINE inline void refine_roots_impl(const RootJob* jobs, int n_jobs) noexcept {
  int job_of[W * kMaxGroups<W>], index[W * kMaxGroups<W>];
  int n_lanes = 0, n_terms = 0;
  for (int q = 0; q < n_jobs; ++q) {
    n_terms = std::max(n_terms, jobs[q].n_terms);
    for (int j = 0; j < jobs[q].n; ++j) job_of[n_lanes] = q, index[n_lanes++] = j;
  }
  if (n_lanes == 0) return;
  refine_groups<W>((n_lanes + W - 1) / W, jobs, job_of, index, n_lanes, n_terms);
}

// Four lanes (AVX2's width: faster than a scalar loop with AVX2, slower without it, where they are
// emulated), built for AVX2 without FMA and plain x86-64; eight lanes for x86-64-v4 with contraction
// off (fused multiply-adds would change the bits). Picked at load time.
#ifdef SF_DSP_WIDE
__attribute__((target_clones("avx2", "default")))
#endif
void refine_roots4(const RootJob* jobs, int n_jobs) noexcept { refine_roots_impl<4>(jobs, n_jobs); }

#ifdef SF_DSP_WIDE
__attribute__((target("arch=x86-64-v4"), optimize("fp-contract=off")))
void refine_roots8(const RootJob* jobs, int n_jobs) noexcept { refine_roots_impl<8>(jobs, n_jobs); }
#endif

void refine_roots(const RootJob* jobs, int n_jobs) noexcept {
#ifdef SF_DSP_WIDE
  if (wide_lanes()) return refine_roots8(jobs, n_jobs);
#endif
  refine_roots4(jobs, n_jobs);
}

// Roots in x of a Chebyshev series on the descending grid (every `stride`-th point), each bracket
// refined by refine_roots; writes them in descending x. Returns the count.
int chebyshev_roots(const double* c, int n_terms, double* x_out, int max_roots, int stride) noexcept {
  const double* grid = cos_grid();
  constexpr int kMax = kMaxLpcOrder + 2;
  Bracket br[kMax];
  int slot[kMax], n = 0, n_br = 0;
  double exact[kMax];
  bool is_exact[kMax] = {};
  // The grid's values kChunk points at a time (independent evaluations, vectorised).
  constexpr int kChunk = 32;
  double gx[kChunk], gf[kChunk];
  int chunk_start = 0, chunk_end = 0;  // the grid indices held: [start, end), every stride-th
  auto value_at = [&](int i) {
    if (i >= chunk_end) {
      int count = 0;
      for (int k = i; k <= kLsfGridPoints && count < kChunk; k += stride) gx[count++] = grid[k];
      const SeriesAt at{c, n_terms, gx, gf, count};
      chebyshev_many(&at, 1);
      chunk_start = i;
      chunk_end = i + count * stride;
    }
    return gf[(i - chunk_start) / stride];
  };
  double x_prev = grid[0];
  double f_prev = value_at(0);
  for (int i = stride; i <= kLsfGridPoints && n < max_roots; i += stride) {
    const double x = grid[i];
    const double f = value_at(i);
    if (f_prev == 0.0) {  // exact root on a grid point
      is_exact[n] = true;
      exact[n++] = x_prev;
    } else if ((f_prev < 0.0) != (f < 0.0) && f != 0.0) {
      slot[n_br] = n++;
      br[n_br++] = {x_prev, f_prev, x, f};
    }
    x_prev = x;
    f_prev = f;
  }
  double refined[kMax];
  const RootJob job{c, n_terms, br, n_br, refined};
  refine_roots(&job, 1);
  for (int j = 0; j < n; ++j)
    if (is_exact[j]) x_out[j] = exact[j];
  for (int j = 0; j < n_br; ++j) x_out[slot[j]] = refined[j];
  return n;
}

// The m roots of a degree-m Chebyshev series near the previous frame's (prev: m roots, descending
// x): interval j runs between the midpoints to prev[j]'s neighbours (the ends: +-1) and is split at
// prev[j]. A degree-m series has at most m roots, so a sign change in each of the m intervals finds
// every root, one per interval, each then refined as on the grid. Two series (P and Q) at once:
// s[q] = {c, m, prev, x_out}; ok[q] false (search the grid) when an interval of series q shows none.
struct SeededSeries {
  const double* c;
  int m;
  const double* prev;
  double* x_out;
};
void seeded_roots(const SeededSeries* s, int n_series, bool* ok) noexcept {
  constexpr int kMax = kMaxLpcOrder + 2;
  double x[2][2 * kMax], f[2][2 * kMax];  // the interval ends x[2j] (j = 0..m) and the splits x[2j+1]
  SeriesAt at[2];
  for (int q = 0; q < n_series; ++q) {
    const int m = s[q].m;
    const double* prev = s[q].prev;
    for (int j = 0; j <= m; ++j) {
      x[q][2 * j] = j == 0 ? 1.0 : j == m ? -1.0 : 0.5 * (prev[j - 1] + prev[j]);
      if (j < m) x[q][2 * j + 1] = prev[j];
    }
    at[q] = {s[q].c, m + 1, x[q], f[q], 2 * m + 1};
  }
  chebyshev_many(at, n_series);
  Bracket br[2][kMax];
  int slot[2][kMax], n_br[2] = {0, 0};
  double refined[2][kMax];
  RootJob jobs[2];
  int n_jobs = 0;
  for (int q = 0; q < n_series; ++q) {
    ok[q] = false;
    bool found = true;
    for (int j = 0; j < s[q].m; ++j) {
      const double f_hi = f[q][2 * j], f_mid = f[q][2 * j + 1], f_lo = f[q][2 * j + 2];
      if (f_hi == 0.0 || f_lo == 0.0 || (f_hi < 0.0) == (f_lo < 0.0)) {
        found = false;
        break;
      }
      if (f_mid == 0.0) {
        s[q].x_out[j] = x[q][2 * j + 1];
        continue;
      }
      slot[q][n_br[q]] = j;
      br[q][n_br[q]++] = (f_mid < 0.0) != (f_hi < 0.0) ? Bracket{x[q][2 * j], f_hi, x[q][2 * j + 1], f_mid}
                                                    : Bracket{x[q][2 * j + 1], f_mid, x[q][2 * j + 2], f_lo};
    }
    if (!found) continue;
    ok[q] = true;
    jobs[n_jobs++] = {s[q].c, s[q].m + 1, br[q], n_br[q], refined[q]};
  }
  refine_roots(jobs, n_jobs);
  for (int q = 0; q < n_series; ++q)
    if (ok[q])
      for (int j = 0; j < n_br[q]; ++j) s[q].x_out[slot[q][j]] = refined[q][j];
}


}  // namespace


bool lpc_to_lsf(const double* a, int order, double* lsf_rad, LsfSeed* seed) noexcept {
  if (order < 1 || order > kMaxLpcOrder) return false;
  // P(z) = A(z) + z^-(p+1) A(1/z), Q(z) = A(z) - z^-(p+1) A(1/z); coefficients k = 0..p+1.
  double p[kMaxLpcOrder + 2], q[kMaxLpcOrder + 2];
  for (int k = 0; k <= order + 1; ++k) {
    const double ak = k <= order ? a[k] : 0.0;
    const double ar = (order + 1 - k) <= order ? a[order + 1 - k] : 0.0;
    p[k] = ak + ar;
    q[k] = ak - ar;
  }
  // Remove the trivial roots, leaving symmetric polynomials whose zero-phase form is a cosine
  // (hence Chebyshev) series: even p: P/(1+z^-1), Q/(1-z^-1); odd p: P as is, Q/(1-z^-2).
  double pp[kMaxLpcOrder + 2], qq[kMaxLpcOrder + 2];
  int deg_p, deg_q;
  if (order % 2 == 0) {
    deg_p = deg_q = order;
    pp[0] = p[0];
    qq[0] = q[0];
    for (int k = 1; k <= order; ++k) {
      pp[k] = p[k] - pp[k - 1];
      qq[k] = q[k] + qq[k - 1];
    }
  } else {
    deg_p = order + 1;
    deg_q = order - 1;
    for (int k = 0; k <= deg_p; ++k) pp[k] = p[k];
    for (int k = 0; k <= deg_q; ++k) qq[k] = q[k] + (k >= 2 ? qq[k - 2] : 0.0);
  }
  // Symmetric degree-2M polynomial c: e^{jwM} C(e^{jw}) = c_M + 2 sum_{m=1}^{M} c_{M-m} cos(m w).
  double cp[kMaxLpcOrder / 2 + 2], cq[kMaxLpcOrder / 2 + 2];
  const int mp = deg_p / 2, mq = deg_q / 2;
  cp[0] = pp[mp];
  for (int m = 1; m <= mp; ++m) cp[m] = 2.0 * pp[mp - m];
  cq[0] = qq[mq];
  for (int m = 1; m <= mq; ++m) cq[m] = 2.0 * qq[mq - m];

  // Roots in x = cos(omega): from the previous frame's when seeded (LSFs move little in 16 ms), else
  // (or when that misses one) on the coarse grid, then the fine one when a coarse cell hides two.
  // P and Q each on its own: a seed that misses sends only its own series to the grid.
  double xp[kMaxLpcOrder / 2 + 2], xq[kMaxLpcOrder / 2 + 2];
  const bool seeds = seed && seed->valid && seed->n_p == mp && seed->n_q == mq;
  bool seeded[2] = {false, false};
  if (seeds) {
    const SeededSeries both[2] = {{cp, mp, seed->x_p, xp}, {cq, mq, seed->x_q, xq}};
    seeded_roots(both, 2, seeded);
  }
  auto search = [&](const double* c, int m, double* x) {
    if (chebyshev_roots(c, m + 1, x, m, kCoarseStride) == m) return 0;
    return chebyshev_roots(c, m + 1, x, m, 1) == m ? 0 : -1;
  };
  const int by_p = seeded[0] ? 1 : search(cp, mp, xp);
  const int by_q = by_p < 0 ? -1 : seeded[1] ? 1 : search(cq, mq, xq);
  const bool found = by_p >= 0 && by_q >= 0;
  if (seed) ++(by_p == 1 && by_q == 1 ? seed->seeded : seed->searched);
  if (seed) seed->valid = found;
  if (!found) {
    flat_lsf(order, lsf_rad);
    return false;
  }
  double roots[kMaxLpcOrder + 2];
  for (int k = 0; k < mp; ++k) roots[k] = std::acos(xp[k]);
  for (int k = 0; k < mq; ++k) roots[mp + k] = std::acos(xq[k]);
  if (seed) {
    seed->n_p = mp;
    seed->n_q = mq;
    std::copy(xp, xp + mp, seed->x_p);
    std::copy(xq, xq + mq, seed->x_q);
  }
  // Each series' roots ascend in omega (x descended): the LSFs are their merge.
  std::merge(roots, roots + mp, roots + mp, roots + order, lsf_rad);
  return true;
}

}  // namespace speechface::dsp
