// speechface engine: many streams on a few worker threads (a server's connections, a benchmark's
// hundreds of microphones). Streams are added and removed while it runs, without locks: a fixed
// table of slots, each owned by one worker (slot i by worker i mod n). The owner adds a Stream and
// the sink its frames go to, later ends its input (close(): a disconnect, the end of audio), and
// frees both once closed(): the worker has handed out every frame and finished the sink.
//
// Each worker's streams share one weigher scratch (models::WeighterScratch), so that it stays in that
// core's cache from stream to stream, and streams whose weighter runs the full Eq. 5 pass share
// codebook passes (PoolBatch). After a round with nothing to do a worker sleeps until the earliest
// time one of its streams can next complete a frame (Stream::input_expected_s), or until add() or
// close() wakes it.
#pragma once

#include <atomic>
#include <memory>
#include <semaphore>
#include <thread>
#include <vector>

#include "stream.h"

namespace speechface::engine {

// A worker's frames in flight: streams whose weighter runs the full Eq. 5 pass (max_candidates over
// 256 or 0, or bounded_search off) queue a frame at a time here, up to the analysis of its LSFs;
// run() weighs them with one pass over the codebook (models::WeighterBatch: bit for bit what each
// would get alone), then completes each stream's frame (smoother, pose). fit() allocates; run() is
// real-time safe.
struct PoolBatch {
  explicit PoolBatch(int capacity) : batch(capacity) {}
  void fit(const models::Codebook& codebook);  // room for its frames
  // Weighs what is staged; done[0 .. returned) are the streams whose frame it completed.
  size_t run();
  models::WeighterBatch batch;
  std::vector<Stream*> staged, done;
  size_t n_staged = 0;
};
inline constexpr int kPoolBatchFrames = 8;  // frames per shared pass (bench_live --batch)

class StreamPool {
 public:
  // model, weighter: what the streams will weigh with (one model for all, as serve's). Each worker's
  // scratch is fitted to it here; a stream that does not fit keeps its own. batch_frames: frames of
  // full-pass streams weighed per shared codebook pass; <= 1, or no model: each alone.
  StreamPool(int n_threads, size_t max_streams, const models::Model* model = nullptr,
             const models::WeighterConfig& weighter = {}, int batch_frames = kPoolBatchFrames);
  ~StreamPool();  // stops the workers; every stream must have been taken out (release())
  StreamPool(const StreamPool&) = delete;
  StreamPool& operator=(const StreamPool&) = delete;

  // A stream and its sink (begun by the caller: sink->begin(stream->layout())); the worker calls
  // write() per frame, which must not block (FrameQueueSink). Returns the slot, or -1 when all are taken.
  int add(Stream* stream, FrameSink* sink);
  // End of the stream's input: its last frames come out, the sink is finished, then closed().
  void close(int slot);
  bool closed(int slot) const;
  // After closed(): the slot is free again; the caller may delete the stream and the sink.
  void release(int slot);
  size_t open_streams() const { return n_open_.load(std::memory_order_relaxed); }
  size_t capacity() const { return slots_.size(); }
  void stop();  // joins the workers (after every stream is released)
  int64_t batched_frames() const;  // frames weighed in a shared pass (PoolBatch); after stop()

 private:
  enum State : int { kFree, kAdding, kActive, kClosing, kClosed };
  struct Slot {
    std::atomic<int> state{kFree};
    Stream* stream = nullptr;  // written before state becomes kActive (release), read after (acquire)
    FrameSink* sink = nullptr;
    bool sink_failed = false;  // worker-side: frames after a failed write are dropped
  };
  struct Wake {  // a sleeping worker's alarm: add() and close() ring it
    std::counting_semaphore<> rung{0};
    std::atomic<bool> pending{false};
  };
  void work(int worker);
  void wake(size_t slot);
  bool drain(Slot& s);  // the stream's ready frames to its sink; true if any
  int n_threads_;
  std::vector<Slot> slots_;
  std::vector<std::unique_ptr<models::WeighterScratch>> scratch_;  // one per worker
  std::vector<std::unique_ptr<PoolBatch>> batches_;                // one per worker, or none
  std::vector<std::unique_ptr<Wake>> wake_;                        // one per worker
  std::vector<std::thread> workers_;
  std::atomic<bool> stopping_{false};
  std::atomic<size_t> n_open_{0};
};

}  // namespace speechface::engine
