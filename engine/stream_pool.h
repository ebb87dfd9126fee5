// speechface engine: many live streams that come and go (a server's connections) on a few worker
// threads. Unlike LivePool (a fixed set added before start), streams are added and removed while
// it runs, without locks: a fixed table of slots, each owned by one worker (slot i by worker
// i mod n). The owner adds a started pipeline (external_threads), later asks to close it (its
// input ends; the worker services it until its sink has drained) and frees it once closed().
#pragma once

#include <atomic>
#include <memory>
#include <thread>
#include <vector>

#include "live.h"

namespace speechface::engine {

class StreamPool {
 public:
  // model, weighter: what the streams will weigh with (serve: one model for all). Each worker's
  // streams then share one weigher scratch, fitted here (models::WeighterScratch); a stream that
  // does not fit it keeps its own.
  // batch_frames: frames of full-pass streams weighed per shared codebook pass (PoolBatch, live.h);
  // <= 1, or no model: each alone.
  StreamPool(int n_threads, size_t max_streams, const models::Model* model = nullptr,
             const models::WeighterConfig& weighter = {}, int batch_frames = kPoolBatchFrames);
  ~StreamPool();  // stops the workers; every pipeline must have been taken out (release())
  StreamPool(const StreamPool&) = delete;
  StreamPool& operator=(const StreamPool&) = delete;

  // A pipeline made with external_threads and started. Returns its slot, or -1 when all are taken.
  int add(LivePipeline* pipe);
  // End of the stream's input (a disconnect, or the end of audio): it finishes, drains, then closed().
  void close(int slot);
  bool closed(int slot) const;
  // After closed(): the slot is free again; the caller may delete the pipeline.
  void release(int slot);
  size_t open_streams() const { return n_open_.load(std::memory_order_relaxed); }
  size_t capacity() const { return slots_.size(); }
  void stop();  // joins the workers (after every stream is released)
  int64_t batched_frames() const;  // frames weighed in a shared pass (PoolBatch); after stop()

 private:
  enum State : int { kFree, kAdding, kActive, kClosing, kClosed };
  struct Slot {
    std::atomic<int> state{kFree};
    LivePipeline* pipe = nullptr;  // written before state becomes kActive (release), read after (acquire)
  };
  void work(int worker);
  int n_threads_;
  std::vector<Slot> slots_;
  std::vector<std::unique_ptr<models::WeighterScratch>> scratch_;  // one per worker
  std::vector<std::unique_ptr<PoolBatch>> batches_;                // one per worker, or none
  std::vector<std::thread> workers_;
  std::atomic<bool> stopping_{false};
  std::atomic<size_t> n_open_{0};
};

}  // namespace speechface::engine
