#include "frame_text.h"

#include <bit>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <string_view>

namespace speechface::io {

using engine::FaceFrame;
using engine::FrameLayout;

namespace {
constexpr double kPow10[] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10};
constexpr int64_t kPow10Int[] = {1, 10, 100, 1000, 10000, 100000, 1000000, 10000000, 100000000, 1000000000,
                                  10000000000, 100000000000, 1000000000000, 10000000000000, 100000000000000,
                                  1000000000000000, 10000000000000000, 100000000000000000};
constexpr double kPow10From4[] = {1e-4, 1e-3, 1e-2, 1e-1, 1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10};  // [e + 4]: 10^e

// round(|v| * 10^p) as printf would round it (to nearest on the exact decimal value), or -1 when that is
// not certain from the double product, or out of the exact-integer range. Below 2^52 the half-way
// points are doubles, so the correctly rounded product never crosses one; it can land on one (the
// exact value either side, or on it: printf's tie), and that, with a margin of a few ulps, is refused.
int64_t scaled_digits(double v, int p) {
  const double x = std::fabs(v) * kPow10[p];
  if (!(x < 4.0e15)) return -1;
  const double fl = std::floor(x), frac = x - fl;
  if (std::fabs(frac - 0.5) <= 8.0 * std::numeric_limits<double>::epsilon() * (x + 1.0)) return -1;
  return static_cast<int64_t>(fl) + (frac > 0.5);
}

// Room a number needs at out: the fast path writes at most a sign, 16 digits, a point, 10 decimals, and
// scratch bytes after them (up to 34 bytes in all); std::to_chars is given the same room (a number that
// needs more: nullptr, and the caller formats it another way).
constexpr int kNumberRoom = 48;
// "00" .. "99".
constexpr char kPairs[] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";
// The 8 decimal digits of v < 10^8, zero-padded, at out: four pair lookups, independent of each other.
inline void put8(char* out, uint32_t v) {
  const uint32_t hi = v / 10000, lo = v % 10000;
  std::memcpy(out, kPairs + 2 * (hi / 100), 2);
  std::memcpy(out + 2, kPairs + 2 * (hi % 100), 2);
  std::memcpy(out + 4, kPairs + 2 * (lo / 100), 2);
  std::memcpy(out + 6, kPairs + 2 * (lo % 100), 2);
}
// q / 10^p with p decimals ("%.<p>f" of a value whose scaled digits are q); trailing zeros of the
// fraction (and then its point) dropped when `strip` ("%g"). Returns the end.
// q < 10^16 (scaled_digits' range). All 16 digits are made, then the wanted ones copied 16 bytes at a
// time (bytes past the number are scratch, overwritten or past the returned end): no loop or branch
// on how many digits the number has (those mispredicted).
char* put_fixed(char* out, bool negative, int64_t q, int p, bool strip) {
  const uint64_t u = static_cast<uint64_t>(q);
  char digits[32] = {};  // the 16 digits, then what a copy reads past them
  put8(digits, static_cast<uint32_t>(u / 100000000));
  put8(digits + 8, static_cast<uint32_t>(u % 100000000));
  // Digits of q (at least 1, for 0): floor(log10(2) * bit width) is that or one less.
  const int guess = (std::bit_width(u) * 1233) >> 12;
  int n = std::max(guess + static_cast<int>(u >= static_cast<uint64_t>(kPow10Int[guess])), 1);
  int end = 16;
  if (strip)
    for (; p > 0 && digits[end - 1] == '0'; --p, --end, --n) {}  // the fraction's trailing zeros (all: no point either)
  const int n_int = std::max(n - p, 1);  // the integer part's digits (a lone 0 below 1)
  char* c = out;
  if (negative) *c++ = '-';
  std::memcpy(c, digits + end - n_int - p, 16);
  if (p == 0) return c + n_int;
  c[n_int] = '.';
  std::memcpy(c + n_int + 1, digits + end - p, 16);
  return c + n_int + 1 + p;
}

// "%.<p>f" (p <= 10) and "%.<P>g" (1 <= P <= 10) without the general formatter, where the digits are
// certain (scaled_digits), written at out (room for kNumberRoom); nullptr: the caller formats it
// another way.
char* put_fast(char* out, double v, int precision, bool general) {
  const bool negative = std::signbit(v);
  if (!general) {
    if (precision > 10) return nullptr;
    const int64_t q = scaled_digits(v, precision);
    if (q < 0) return nullptr;
    return put_fixed(out, negative, q, precision, false);
  }
  // %g: X = the decimal exponent after rounding to P significant digits; fixed notation with P - 1 - X
  // decimals when -4 <= X < P (else exponent notation: not here), trailing zeros dropped.
  const int P = precision == 0 ? 1 : precision;
  if (P > 10) return nullptr;
  if (v == 0.0) {
    if (negative) *out++ = '-';
    *out++ = '0';
    return out;
  }
  const double a = std::fabs(v);
  if (!(a >= 1e-4) || !(a < kPow10[P])) return nullptr;
  // floor(log10(a)) from the powers of ten (a first guess: corrected below, as log10's was): -4 and
  // one for each of 10^-3 .. 10^(P-1) at or below a, counted without a branch (the loop's exit, at a
  // different count each number, mispredicted).
  int X = -4;
  for (int e = -3; e <= P - 1; ++e) X += a >= kPow10From4[e + 4];
  for (int attempt = 0; attempt < 3; ++attempt) {
    const int p = P - 1 - X;
    if (X < -4 || X >= P || p > 10) return nullptr;
    const int64_t q = scaled_digits(v, p);
    if (q < 0) return nullptr;
    if (q >= static_cast<int64_t>(kPow10[P])) {  // rounded up to the next power of ten
      ++X;
      continue;
    }
    if (q < static_cast<int64_t>(kPow10[P - 1])) {  // the guess overestimated the exponent
      --X;
      continue;
    }
    return put_fixed(out, negative, q, p, true);
  }
  return nullptr;
}

// "%.<precision>f" or "%.<precision>g" of v at out (room for kNumberRoom): "nan" for non-finite
// values, the fast path, else std::to_chars (specified as printf's output); nullptr when that needs
// more room (a huge value in fixed notation).
char* put_number(char* out, double v, int precision, bool general) {
  if (!std::isfinite(v)) {
    std::memcpy(out, "nan", 3);
    return out + 3;
  }
  if (char* e = put_fast(out, v, precision, general)) return e;
  const auto r = std::to_chars(out, out + kNumberRoom, v, general ? std::chars_format::general : std::chars_format::fixed,
                               precision);
  return r.ec == std::errc() ? r.ptr : nullptr;
}
}  // namespace

void append_number(std::string& s, double v, const char* fmt) {
  if (!std::isfinite(v)) {
    s += "nan";
    return;
  }
  char buf[64];
  // "%.<p>f" and "%.<p>g": printf's output for the same precision, by exact integer digits where they
  // are certain, else by std::to_chars (specified as printf's output, and several times faster than
  // it); anything else by snprintf.
  const size_t len = std::strlen(fmt);
  if (len >= 4 && len <= 5 && fmt[0] == '%' && fmt[1] == '.' && (fmt[len - 1] == 'f' || fmt[len - 1] == 'g')) {
    int precision = 0;
    bool digits = true;
    for (size_t i = 2; i + 1 < len; ++i) {
      digits = digits && fmt[i] >= '0' && fmt[i] <= '9';
      precision = precision * 10 + (fmt[i] - '0');
    }
    if (digits) {
      if (char* e = put_number(buf, v, precision, fmt[len - 1] == 'g')) {
        s.append(buf, e);
        return;
      }
    }
  }
  const int n = std::snprintf(buf, sizeof buf, fmt, v);
  if (n < 0) return;
  if (static_cast<size_t>(n) < sizeof buf) {
    s.append(buf, static_cast<size_t>(n));
  } else {  // longer than buf (a huge value in fixed notation): whole, not cut
    std::string big(static_cast<size_t>(n) + 1, '\0');
    std::snprintf(big.data(), big.size(), fmt, v);
    s.append(big.data(), static_cast<size_t>(n));
  }
}

std::string format_number(double v, const char* fmt) {
  std::string s;
  append_number(s, v, fmt);
  return s;
}

std::string csv_header(const std::vector<std::string>& cols, int n_pcs) {
  std::string s = "time_s";
  for (int k = 0; k < n_pcs; ++k) s += ",pc" + std::to_string(k + 1);
  for (const auto& c : cols) s += "," + c;
  return s + "\n";
}

void append_csv_row(std::string& s, double time_s, const double* pcs, int n_pcs, const double* points, int n_dims) {
  // The row in one buffer, appended whenever it could not take another number (and at the end).
  char row[1024];
  char* at = row;
  auto put = [&](double v, int precision, bool general, const char* fmt) {
    if (at + 1 + kNumberRoom > row + sizeof row) {
      s.append(row, at);
      at = row;
    }
    if (char* e = put_number(at, v, precision, general)) {
      at = e;
    } else {  // longer than the fast path's room
      s.append(row, at);
      at = row;
      append_number(s, v, fmt);
    }
  };
  put(time_s, 6, false, "%.6f");
  for (int k = 0; k < n_pcs; ++k) {
    *at++ = ',';
    put(pcs[k], 6, true, "%.6g");
  }
  for (int d = 0; d < n_dims; ++d) {
    *at++ = ',';
    put(points[d], 4, false, "%.4f");
  }
  *at++ = '\n';
  s.append(row, at);
}

std::string csv_row(double time_s, const double* pcs, int n_pcs, const double* points, int n_dims) {
  std::string s;
  append_csv_row(s, time_s, pcs, n_pcs, points, n_dims);
  return s;
}

std::string csv_controls_header(const FrameLayout& layout) {
  std::string s;
  if (!layout.controls) return s;
  for (int c : layout.blendshapes) s += ",bs_" + layout.name(c);
  for (int c : layout.visemes) s += ",vis_" + layout.name(c);
  return s;
}

std::string csv_controls(const FrameLayout& layout, const float* v) {
  std::string s;
  if (!layout.controls) return s;
  for (const auto* ids : {&layout.blendshapes, &layout.visemes})
    for (int c : *ids) {
      s += ',';
      append_number(s, v[c], "%.4f");
    }
  return s;
}

namespace {
// A JSON string body (ours are plain; a rig's rename may hold anything), appended.
void append_escaped(std::string& s, std::string_view in) {
  for (char ch : in) {
    const unsigned char u = static_cast<unsigned char>(ch);
    if (ch == '"' || ch == '\\') {
      s += '\\';
      s += ch;
    } else if (u < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", u);
      s += b;
    } else {
      s += ch;
    }
  }
}
}  // namespace

// One buffer, appended in place (a server formats one per stream per 60 Hz frame).
std::string json_frame(const FaceFrame& f, const FrameLayout& layout) {
  const auto& cols = layout.point_columns;
  std::string s;
  s.reserve(static_cast<size_t>(256 + 16 * f.n_pcs + 24 * f.n_dims + (f.has_controls ? 32 * models::kNumControls : 0)));
  auto number = [&](const char* key, double v, const char* fmt) {
    s += key;
    append_number(s, v, fmt);
  };
  s += "{\"frame\":";
  char index[24];
  s.append(index, static_cast<size_t>(std::to_chars(index, index + sizeof index, f.index).ptr - index));
  number(",\"pose_time_s\":", f.pose_time_s, "%.6f");
  number(",\"capture_time_s\":", f.capture_time_s, "%.6f");
  number(",\"pose_capture_time_s\":", f.pose_capture_time_s, "%.6f");
  number(",\"emit_time_s\":", f.emit_time_s, "%.6f");
  s += f.speech ? ",\"speech\":true" : ",\"speech\":false";
  number(",\"energy_db\":", f.energy_db, "%.2f");
  if (std::isfinite(f.aperture_mm)) number(",\"aperture_mm\":", f.aperture_mm, "%.4f");
  else s += ",\"aperture_mm\":null";
  s += ",\"pcs\":[";
  for (int k = 0; k < f.n_pcs; ++k) {
    if (k) s += ',';
    append_number(s, f.pcs[k]);
  }
  s += "],\"points\":{";
  for (int d = 0; d < f.n_dims; ++d) {
    s += d ? ",\"" : "\"";
    s += cols[d];
    s += "\":";
    append_number(s, f.points[d], "%.4f");
  }
  s += '}';
  if (layout.controls && f.has_controls) {
    auto group = [&](const char* key, const std::vector<int>& ids) {
      s += key;
      for (size_t i = 0; i < ids.size(); ++i) {
        s += i ? ",\"" : "\"";
        append_escaped(s, layout.name_view(ids[i], layout.name_set));
        s += "\":";
        append_number(s, f.controls[ids[i]], "%.4f");
      }
      s += '}';
    };
    group(",\"blendshapes\":{", layout.blendshapes);
    group(",\"visemes\":{", layout.visemes);
  }
  s += '}';
  return s;
}

}  // namespace speechface::io
