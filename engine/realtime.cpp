#include "realtime.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#ifdef _WIN32
#ifndef WIN32_LEAN_AND_MEAN
#define WIN32_LEAN_AND_MEAN
#endif
#ifndef NOMINMAX
#define NOMINMAX
#endif
#include <windows.h>
#endif

namespace speechface::engine {

#ifdef __EMSCRIPTEN__
// The host's clock (js/src/core.js: performance.now or Date.now), returned as a double. WASI's
// clock_time_get passes an i64 precision, which JavaScript receives as a new BigInt every call: an
// allocation on the audio thread for every block.
extern "C" double speechface_now_ms(void);
double steady_now_s() noexcept { return 1e-3 * speechface_now_ms(); }
#else
// steady_clock: CLOCK_MONOTONIC on Linux (the clock the io edge's clock_gettime calls read), the
// performance counter on Windows.
double steady_now_s() noexcept {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
#endif

#ifdef _WIN32
namespace {
struct HighResolutionTimer {  // one per sleeping thread, closed when it ends
  HANDLE h = CreateWaitableTimerExW(nullptr, nullptr, 0x00000002 /* CREATE_WAITABLE_TIMER_HIGH_RESOLUTION */, TIMER_ALL_ACCESS);
  ~HighResolutionTimer() {
    if (h) CloseHandle(h);
  }
};
}  // namespace

void sleep_s(double seconds) noexcept {
  if (!(seconds > 0)) {
    SwitchToThread();
    return;
  }
  thread_local HighResolutionTimer timer;
  if (timer.h) {
    LARGE_INTEGER due;  // relative, in 100 ns units
    due.QuadPart = -std::max<LONGLONG>(1, static_cast<LONGLONG>(std::ceil(seconds * 1e7)));
    if (SetWaitableTimer(timer.h, &due, 0, nullptr, nullptr, FALSE) && WaitForSingleObject(timer.h, INFINITE) == WAIT_OBJECT_0) return;
  }
  Sleep(static_cast<DWORD>(std::ceil(seconds * 1e3)));
}
#else
void sleep_s(double seconds) noexcept {
  if (!(seconds > 0)) {
    std::this_thread::yield();
    return;
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
}
#endif

}  // namespace speechface::engine
