// speechface io: the edge's files, one header for all of them: audio (audio_file.h), a corpus's
// trajectories, labels and manifests (corpus_file.h), atomic output and the model file
// (atomic_file.h).
#pragma once

#include "atomic_file.h"
#include "audio_file.h"
#include "corpus_file.h"
