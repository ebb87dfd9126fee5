// Queue stress: the audio block queue (one producer, one consumer) under randomised timing, millions
// of samples, every one checked for order and value, every dropped block counted. Built and run
// under ThreadSanitizer by scripts/test.sh (SPEECHFACE_TSAN build).
#include <gtest/gtest.h>

#include <atomic>
#include <random>
#include <thread>
#include <vector>

#include "engine/queue.h"

using namespace speechface;

namespace {
constexpr int64_t kWrap = 1 << 23;  // sample value = frame index mod 2^23 (exact in float)
// A block's first frame, from its first sample's value (the streams here are shorter than kWrap).
int64_t first_frame(const engine::AudioBlock& b) { return static_cast<int64_t>(b.samples[0]); }

void jitter(std::mt19937& rng) {
  const int r = static_cast<int>(rng() % 100);
  if (r < 2) std::this_thread::sleep_for(std::chrono::microseconds(rng() % 300));
  else if (r < 20) std::this_thread::yield();
}

struct Outcome {
  int64_t frames_pushed = 0, frames_received = 0, blocks_received = 0, gap_blocks = 0;
  uint64_t dropped_blocks = 0;
  bool order_ok = true, values_ok = true;
};

// stall_every > 0: every stall_every blocks the consumer stops reading until the writer overflows (a reader that falls
// behind in bursts, so that the small queue certainly overflows whatever the machine's speed).
Outcome stress(size_t capacity, int64_t total_frames, uint32_t seed, int stall_every = 0) {
  EXPECT_LT(total_frames, kWrap) << "first_frame() reads the frame index from the sample value";
  engine::BlockQueue q(capacity);
  Outcome o;
  std::atomic<bool> done{false};
  std::thread producer([&] {
    std::mt19937 rng(seed);
    std::vector<float> buf(3 * engine::kMaxBlockFrames);
    int64_t next = 0;
    while (next < total_frames) {
      const uint32_t n = std::min<int64_t>(1 + rng() % buf.size(), total_frames - next);
      for (uint32_t i = 0; i < n; ++i) buf[i] = static_cast<float>((next + i) % kWrap);
      q.push(buf.data(), n, 1, 0.0);
      next += n;
      jitter(rng);
    }
    done = true;
  });
  std::thread consumer([&] {
    std::mt19937 rng(seed + 1);
    engine::AudioBlock b;
    int64_t expect = 0;
    for (;;) {
      if (q.pop(b)) {
        const int64_t first = first_frame(b);
        if (first < expect) o.order_ok = false;
        if (first > expect) ++o.gap_blocks;  // the next block starts later: something was dropped
        for (uint32_t i = 0; i < b.n; ++i)
          if (b.samples[i] != static_cast<float>((first + i) % kWrap)) o.values_ok = false;
        expect = first + b.n;
        o.frames_received += b.n;
        ++o.blocks_received;
        jitter(rng);
        if (stall_every > 0 && o.blocks_received % stall_every == 0) {
          // Stall until the writer overflows the queue (or 2 s pass): an overflow on any machine speed.
          const uint64_t before = q.n_dropped_blocks.load();
          for (int i = 0; i < 2000 && q.n_dropped_blocks.load() == before && !done.load(); ++i)
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
      } else if (done.load()) {
        if (!q.pop(b)) break;
        // One more arrived between the checks: handle it the same way.
        if (first_frame(b) < expect) o.order_ok = false;
        expect = first_frame(b) + b.n;
        o.frames_received += b.n;
        ++o.blocks_received;
      }
    }
  });
  producer.join();
  consumer.join();
  o.frames_pushed = q.n_frames_in.load();
  o.dropped_blocks = q.n_dropped_blocks.load();
  return o;
}
}  // namespace

// A queue large enough never to fill: every sample arrives, in order, unchanged.
TEST(QueueStress, LosslessWhenRoomyOrderAndValuesExact) {
  const auto o = stress(1 << 14, 4'000'000, 1);
  EXPECT_TRUE(o.order_ok);
  EXPECT_TRUE(o.values_ok);
  EXPECT_EQ(o.dropped_blocks, 0u);
  EXPECT_EQ(o.frames_received, o.frames_pushed);
  EXPECT_EQ(o.frames_pushed, 4'000'000);
}

// A tiny queue (moodycamel rounds it up to two 32-slot blocks) and a reader that stalls: blocks are
// dropped, but each drop is counted, what arrives
// is in order and exact, and received + dropped accounts for every block pushed.
TEST(QueueStress, OverflowDropsAreCountedNeverSilent) {
  const auto o = stress(4, 4'000'000, 2, /*stall_every=*/1000);
  SCOPED_TRACE("pushed " + std::to_string(o.frames_pushed) + " received " + std::to_string(o.frames_received) +
               " blocks " + std::to_string(o.blocks_received) + " dropped " + std::to_string(o.dropped_blocks) +
               " gaps " + std::to_string(o.gap_blocks));
  EXPECT_TRUE(o.order_ok);
  EXPECT_TRUE(o.values_ok);
  EXPECT_GT(o.dropped_blocks, 0u) << "the test did not overflow the queue";
  EXPECT_LE(o.frames_received, o.frames_pushed);
  EXPECT_GE(o.dropped_blocks, static_cast<uint64_t>(o.gap_blocks)) << "a gap without a counted drop";
  const int64_t lost = o.frames_pushed - o.frames_received;
  EXPECT_GE(lost, static_cast<int64_t>(o.dropped_blocks)) << "more drops counted than frames lost";
  EXPECT_LE(lost, static_cast<int64_t>(o.dropped_blocks) * engine::kMaxBlockFrames) << "frames lost beyond the counted drops";
}

// A block copies its header and the n samples it holds (into and out of the queue), never more than
// the array: a block of 3 and one claiming more than kMaxBlockFrames.
TEST(AudioBlockCopy, CopiesHeaderAndHeldSamples) {
  engine::AudioBlock a;
  a.capture_time_s = 6.5;
  a.clock_frame = 12400;
  a.n = 3;
  for (int i = 0; i < engine::kMaxBlockFrames; ++i) a.samples[i] = static_cast<float>(i + 1);
  engine::AudioBlock b;
  for (float& v : b.samples) v = -1.0f;
  b = a;
  EXPECT_EQ(b.capture_time_s, 6.5);
  EXPECT_EQ(b.clock_frame, 12400);
  ASSERT_EQ(b.n, 3u);
  EXPECT_EQ(b.samples[0], 1.0f);
  EXPECT_EQ(b.samples[2], 3.0f);
  EXPECT_EQ(b.samples[3], -1.0f);  // past n: not copied
  a.n = engine::kMaxBlockFrames + 100;  // corrupt: clamped to the array
  const engine::AudioBlock c(a);
  ASSERT_EQ(c.n, static_cast<uint32_t>(engine::kMaxBlockFrames));
  EXPECT_EQ(c.samples[engine::kMaxBlockFrames - 1], static_cast<float>(engine::kMaxBlockFrames));
}
