// speechface io: file playback as a live source (libsndfile decodes; the pipeline resamples).
// realtime = paced by the clock (blocks dropped when the queue is full, as a device would), else as
// fast as the consumer takes them, without dropping.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "engine/queue.h"
#include "engine/source.h"

namespace speechface::io {

// File source at the file's own rate (decoded and mixed to mono up front; rate_hz() says the rate).
// max_s > 0 keeps only the first max_s seconds of audio.
std::unique_ptr<engine::Source> open_file_source(const std::string& path, bool realtime, int block_frames,
                                                 engine::BlockQueue& queue, double max_s = 0.0);
// Same, from samples already in memory (built-in speech).
std::unique_ptr<engine::Source> open_memory_source(std::vector<float> samples, double rate_hz, bool realtime,
                                           int block_frames, engine::BlockQueue& queue, std::string name);

}  // namespace speechface::io
