#include "stream_pool.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace speechface::engine {
namespace {
constexpr double kIdlePollS = 0.0005;
constexpr double kMaxIdleS = 0.005;  // bounds how late a new or closing stream is noticed
}  // namespace

StreamPool::StreamPool(int n_threads, size_t max_streams, const models::Model* model,
                       const models::WeighterConfig& weighter, int batch_frames)
    : n_threads_(n_threads < 1 ? 1 : n_threads), slots_(max_streams < 1 ? 1 : max_streams) {
  for (int t = 0; t < n_threads_; ++t) {
    scratch_.push_back(std::make_unique<models::WeighterScratch>());
    if (model) scratch_.back()->fit(model->codebook, weighter);
    batches_.push_back(model && batch_frames > 1 ? std::make_unique<PoolBatch>(batch_frames) : nullptr);
    if (batches_.back()) batches_.back()->fit(model->codebook);
  }
  for (int t = 0; t < n_threads_; ++t) workers_.emplace_back([this, t] { work(t); });
}

StreamPool::~StreamPool() { stop(); }

void StreamPool::stop() {
  stopping_ = true;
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

int StreamPool::add(LivePipeline* pipe) {
  if (!pipe->config_.external_threads) throw std::invalid_argument("StreamPool: pipeline was not made with external_threads");
  for (size_t i = 0; i < slots_.size(); ++i) {
    int expected = kFree;
    if (!slots_[i].state.compare_exchange_strong(expected, kAdding)) continue;
    pipe->pooled_ = true;
    pipe->weighter_.share_scratch(scratch_[i % static_cast<size_t>(n_threads_)].get());  // or keeps its own
    // Batched when it runs the full pass (a stream of another codebook is then weighed alone in it).
    PoolBatch* batch = batches_[i % static_cast<size_t>(n_threads_)].get();
    pipe->batch_ = batch && pipe->weighter_.full_pass() ? batch : nullptr;
    slots_[i].pipe = pipe;
    slots_[i].state.store(kActive, std::memory_order_release);
    n_open_.fetch_add(1, std::memory_order_relaxed);
    return static_cast<int>(i);
  }
  return -1;
}

void StreamPool::close(int slot) {
  Slot& s = slots_[static_cast<size_t>(slot)];
  s.pipe->end_input();
  int expected = kActive;
  s.state.compare_exchange_strong(expected, kClosing, std::memory_order_acq_rel);
}

bool StreamPool::closed(int slot) const { return slots_[static_cast<size_t>(slot)].state.load(std::memory_order_acquire) == kClosed; }

void StreamPool::release(int slot) {
  Slot& s = slots_[static_cast<size_t>(slot)];
  s.pipe->weighter_.share_scratch(nullptr);  // its own again: it may outlive the pool
  s.pipe->batch_ = nullptr;
  s.pipe = nullptr;
  s.state.store(kFree, std::memory_order_release);
  n_open_.fetch_sub(1, std::memory_order_relaxed);
}

void StreamPool::work(int t) {
  PoolBatch* batch = batches_[static_cast<size_t>(t)].get();
  while (!stopping_.load(std::memory_order_relaxed)) {
    bool busy = false;
    double wake_s = std::numeric_limits<double>::infinity();
    for (size_t i = static_cast<size_t>(t); i < slots_.size(); i += static_cast<size_t>(n_threads_)) {
      Slot& s = slots_[i];
      const int st = s.state.load(std::memory_order_acquire);
      if (st != kActive && st != kClosing) continue;
      LivePipeline* p = s.pipe;
      if (batch && batch->batch.full()) busy |= batch->run();
      busy |= p->service();
      wake_s = std::min(wake_s, p->input_expected_s());  // before it is handed back: then the owner may free it
      if (p->done()) {
        int expected = kClosing;  // only a closing stream is handed back (an active one waits for close())
        s.state.compare_exchange_strong(expected, kClosed, std::memory_order_acq_rel);
      }
    }
    if (batch) busy |= batch->run();
    if (busy) continue;
    const double wait_s = std::min(wake_s - steady_now_s(), kMaxIdleS);
    std::this_thread::sleep_for(std::chrono::duration<double>(wait_s > kIdlePollS ? wait_s : kIdlePollS));
  }
}

}  // namespace speechface::engine
