#include "queue.h"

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

std::atomic<RtProbe> g_rt_probe{nullptr};

// steady_clock: CLOCK_MONOTONIC on Linux (the clock the io edge's clock_gettime calls read), the
// performance counter on Windows.
double steady_now_s() noexcept {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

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

BlockQueue::BlockQueue(size_t capacity_blocks)
    : capacity_(capacity_blocks), queue_(capacity_blocks, 1, 0), token_(queue_) {}

bool BlockQueue::push(const float* in, uint32_t n_frames, int n_channels, double capture_time_s) noexcept {
  const RtSection rt;
  n_callbacks.fetch_add(1, std::memory_order_relaxed);
  bool ok = true;
  const int64_t base = n_frames_in.load(std::memory_order_relaxed);
  uint32_t done = 0;
  while (done < n_frames) {
    const uint32_t n = std::min<uint32_t>(kMaxBlockFrames, n_frames - done);
    scratch_.n = n;
    scratch_.capture_time_s = capture_time_s;
    scratch_.clock_frame = base + n_frames - 1;
    if (!in) {
      for (uint32_t i = 0; i < n; ++i) scratch_.samples[i] = 0.0f;
    } else if (n_channels == 1) {
      for (uint32_t i = 0; i < n; ++i) scratch_.samples[i] = in[done + i];
    } else {
      const float g = 1.0f / static_cast<float>(n_channels);
      for (uint32_t i = 0; i < n; ++i) {
        float acc = 0.0f;
        for (int c = 0; c < n_channels; ++c) acc += in[(done + i) * n_channels + c];
        scratch_.samples[i] = acc * g;
      }
    }
    if (queue_.try_enqueue(token_, scratch_)) {
      n_pushed_.store(n_pushed_.load(std::memory_order_relaxed) + 1, std::memory_order_release);  // one producer
    } else {
      n_dropped_blocks.fetch_add(1, std::memory_order_relaxed);
      ok = false;
    }
    done += n;
  }
  n_frames_in.store(base + n_frames, std::memory_order_relaxed);
  return ok;
}

}  // namespace speechface::engine
