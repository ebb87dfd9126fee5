#include "stream_pool.h"

#include <chrono>
#include <cmath>
#include <limits>

namespace speechface::engine {
namespace {
constexpr double kIdlePollS = 0.0005;
// A worker that knows of no frame to come sleeps at most this long: add() and close() wake it, and
// every needless wake-up costs a round over all of its streams.
constexpr double kMaxIdleS = 0.02;
}  // namespace

void PoolBatch::fit(const models::Codebook& codebook) {
  batch.fit(codebook);
  staged.resize(static_cast<size_t>(batch.capacity()));
  done.resize(staged.size());
}

size_t PoolBatch::run() {
  if (batch.size() == 0) return 0;
  const double t0 = steady_now_s();
  const int n = batch.size();
  batch.run();
  const double share_s = (steady_now_s() - t0) / n;
  const size_t n_done = n_staged;
  std::copy_n(staged.begin(), n_done, done.begin());
  n_staged = 0;
  for (size_t i = 0; i < n_done; ++i) done[i]->complete_staged(share_s);
  return n_done;
}

StreamPool::StreamPool(int n_threads, size_t max_streams, const models::Model* model,
                       const models::WeighterConfig& weighter, int batch_frames)
    : n_threads_(n_threads < 1 ? 1 : n_threads), slots_(max_streams < 1 ? 1 : max_streams) {
  for (int t = 0; t < n_threads_; ++t) {
    scratch_.push_back(std::make_unique<models::WeighterScratch>());
    if (model) scratch_.back()->fit(model->codebook, weighter);
    batches_.push_back(model && batch_frames > 1 ? std::make_unique<PoolBatch>(batch_frames) : nullptr);
    wake_.push_back(std::make_unique<Wake>());
    if (batches_.back()) batches_.back()->fit(model->codebook);
  }
  for (int t = 0; t < n_threads_; ++t) workers_.emplace_back([this, t] { work(t); });
}

StreamPool::~StreamPool() { stop(); }

void StreamPool::stop() {
  stopping_ = true;
  for (size_t t = 0; t < wake_.size(); ++t) wake(t);
  for (auto& w : workers_)
    if (w.joinable()) w.join();
  workers_.clear();
}

int64_t StreamPool::batched_frames() const {
  int64_t n = 0;
  for (const auto& b : batches_)
    if (b) n += b->batch.shared_frames;
  return n;
}

int StreamPool::add(Stream* stream, FrameSink* sink) {
  for (size_t i = 0; i < slots_.size(); ++i) {
    int expected = kFree;
    if (!slots_[i].state.compare_exchange_strong(expected, kAdding)) continue;
    const size_t worker = i % static_cast<size_t>(n_threads_);
    stream->use_pool(scratch_[worker].get(), batches_[worker].get(), static_cast<int>(i));
    slots_[i].stream = stream;
    slots_[i].sink = sink;
    slots_[i].sink_failed = false;
    slots_[i].state.store(kActive, std::memory_order_release);
    n_open_.fetch_add(1, std::memory_order_relaxed);
    wake(i);
    return static_cast<int>(i);
  }
  return -1;
}

void StreamPool::close(int slot) {
  Slot& s = slots_[static_cast<size_t>(slot)];
  s.stream->end_input();
  int expected = kActive;
  s.state.compare_exchange_strong(expected, kClosing, std::memory_order_acq_rel);
  wake(static_cast<size_t>(slot));
}

void StreamPool::wake(size_t slot) {
  Wake& w = *wake_[slot % static_cast<size_t>(n_threads_)];
  if (!w.pending.exchange(true, std::memory_order_acq_rel)) w.rung.release();  // one ring until it wakes
}

bool StreamPool::closed(int slot) const { return slots_[static_cast<size_t>(slot)].state.load(std::memory_order_acquire) == kClosed; }

void StreamPool::release(int slot) {
  Slot& s = slots_[static_cast<size_t>(slot)];
  s.stream->use_pool(nullptr, nullptr, -1);  // its own scratch again: it may outlive the pool
  s.stream = nullptr;
  s.sink = nullptr;
  s.state.store(kFree, std::memory_order_release);
  n_open_.fetch_sub(1, std::memory_order_relaxed);
}

bool StreamPool::drain(Slot& s) {
  bool any = false;
  while (const FaceFrame* f = s.stream->next()) {
    any = true;
    if (!s.sink_failed && !s.sink->write(*f)) s.sink_failed = true;  // the sink says why (error())
  }
  return any;
}

void StreamPool::work(int t) {
  PoolBatch* batch = batches_[static_cast<size_t>(t)].get();
  // A batch run completes the frames of several streams: hand each out at once.
  auto run_batch = [&] {
    bool any = false;
    for (size_t n; batch && (n = batch->run()) > 0;) {
      any = true;
      for (size_t i = 0; i < n; ++i) drain(slots_[static_cast<size_t>(batch->done[i]->pool_tag())]);  // may stage their next
    }
    return any;
  };
  while (!stopping_.load(std::memory_order_relaxed)) {
    bool busy = false;
    double wake_s = std::numeric_limits<double>::infinity();
    for (size_t i = static_cast<size_t>(t); i < slots_.size(); i += static_cast<size_t>(n_threads_)) {
      Slot& s = slots_[i];
      const int st = s.state.load(std::memory_order_acquire);
      if (st != kActive && st != kClosing) continue;
      if (batch && batch->batch.full()) busy |= run_batch();
      busy |= drain(s);
      wake_s = std::min(wake_s, s.stream->input_expected_s());  // before it is handed back: then the owner may free it
      if (st == kClosing && s.stream->done()) {  // only a closing stream is handed back (an active one waits for close())
        if (!s.sink_failed) s.sink->finish();
        int expected = kClosing;
        s.state.compare_exchange_strong(expected, kClosed, std::memory_order_acq_rel);
      }
    }
    busy |= run_batch();
    if (busy) continue;
    const double wait_s = std::min(wake_s - steady_now_s(), kMaxIdleS);
    Wake& w = *wake_[static_cast<size_t>(t)];
    (void)w.rung.try_acquire_for(std::chrono::duration<double>(wait_s > kIdlePollS ? wait_s : kIdlePollS));
    w.pending.store(false, std::memory_order_release);
  }
}

}  // namespace speechface::engine
