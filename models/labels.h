// speechface models: phone labels of an utterance (text-assisted synthesis, Eq. 4; training).
#pragma once

#include <string>
#include <vector>

namespace speechface::models {

// Phone labels of one utterance: label k spans [start_s[k], end_s[k]).
struct Labels {
  std::vector<double> start_s, end_s;
  std::vector<std::string> phone;
  bool empty() const { return phone.empty(); }
};

// Canonical phone symbol: ARPAbet stress digits dropped (AH0 -> AH), silence symbols
// (sil, sp, pau, h#, #, <p:>, &p:, empty) mapped to "sil". Case is kept (SAMPA is case-sensitive).
std::string canonical_phone(const std::string& label);

}  // namespace speechface::models
