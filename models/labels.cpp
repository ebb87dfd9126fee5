#include "labels.h"

#include <algorithm>

namespace speechface::models {

std::string canonical_phone(const std::string& label) {
  std::string s = label;
  static const char* kSilence[] = {"sil", "SIL", "sp", "SP", "pau", "PAU", "h#", "#", "<p:>", "&p:", "<p>", ""};
  for (const char* q : kSilence)
    if (s == q) return "sil";
  // ARPAbet: all upper-case letters followed by one stress digit.
  if (s.size() >= 2 && (s.back() == '0' || s.back() == '1' || s.back() == '2') &&
      std::all_of(s.begin(), s.end() - 1, [](char c) { return c >= 'A' && c <= 'Z'; }))
    s.pop_back();
  return s;
}

}  // namespace speechface::models
