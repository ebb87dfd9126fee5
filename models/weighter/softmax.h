// speechface models, inside the weigher: Eq. 6-8, the softmax over the candidates with the search for
// gamma on a grid (Eq. 7: the gamma whose weighted LSFs come nearest the frame's, by Eq. 5's
// distance) and the weighted PC sums (Eq. 8). Internal.
#pragma once

#include <vector>

#include "kernels.h"

namespace speechface::models::detail {

// For each of n_g gammas: out[g][k] += sum_c v[g][c] L[cand[c]][k], wsum[g] += sum_c v[g][c].
void weighted_sums(const double* v, int n_g, int64_t v_stride, int64_t m, const float* L, const int32_t* cand, int order,
                   double* out, double* wsum) noexcept;
// Eq. 6's numerators v = exp(-gamma (d - d_min)) for every gamma of the grid, chunk by chunk.
void numerators(const double* dd, int64_t m, const double* gammas, int n_g, double prune, double* run, const double* step,
                double* v) noexcept;
// Eq. 8: pcs[k] += sum_c v[c] F[cand[c]][k].
void pc_sums(const double* v, const int32_t* cand, int64_t n, const float* F, int n_pcs, double* pcs) noexcept;
std::vector<double> gamma_grid(const WeighterConfig& c);  // throws on a bad grid

}  // namespace speechface::models::detail
