/* speechface: speech in, 60 Hz face frames out (Arslan & Talkin, "Speech driven 3-D face point
 * trajectory synthesis"). The embeddable engine: no device, file or network library behind it.
 *
 *   speechface_model*  model  = speechface_model_builtin();      // or speechface_model_load("my.sfm")
 *   speechface_stream* stream = speechface_stream_create(model, 48000, NULL);
 *   audio thread:  speechface_stream_push(stream, samples, n);   // mono float, any block size
 *   your thread:   speechface_frame f; f.struct_size = sizeof f;
 *                  while (speechface_stream_pop(stream, &f) == 1) use(&f);
 *   speechface_stream_destroy(stream); speechface_model_free(model);
 *
 * A whole file at once (a batch job, a game baking lip-sync): make the queue hold it
 * (options.queue_blocks, blocks of up to 512 samples, at most 65536 = 33.5 M samples), push it,
 * speechface_stream_finish, then pop until 0: every frame comes out, none is dropped. The default
 * queue holds 512 blocks (each push is cut into blocks of up to 512 samples: one push of 16 s at
 * 16 kHz, 5.4 s at 48 kHz; 512 pushes of a 256-sample callback); a push that does not fit returns 1
 * and counts what it dropped in speechface_stats.audio_blocks_dropped. Pop while pushing to keep up.
 *
 * Units: seconds, Hz, millimetres (points, aperture), dBFS (energy); controls in [0, 1].
 * Threads: each stream has ONE pusher (typically the audio callback) and ONE popper (any other
 *   thread, or the same one). speechface_stream_finish is called by the pusher after its last push,
 *   or by any thread once the pusher has stopped (it sets an atomic flag; a push after it returns
 *   -1). speechface_stream_stats may be called from any thread. Streams are independent: many may
 *   run at once on many threads. Models are immutable once made (speechface_model_set_low_latency_twin
 *   before any stream) and may be shared by any number of streams and threads. One thread that
 *   both feeds and takes frames may use speechface_stream_process instead: no queue at all.
 * Lifetimes: a model must outlive every stream made from it. A frame is a plain struct the caller
 *   owns. Strings returned by the library live as long as their model (names) or the process
 *   (speechface_version, speechface_control_name, speechface_strerror); speechface_last_error's
 *   until the next call on that thread.
 * Real time: speechface_stream_push never allocates, locks, blocks or logs. The analysis
 *   (resampling to 16 kHz, LPC/LSF, the codebook weighting of Eq. 5-8, the causal smoother) runs
 *   inside speechface_stream_pop, on the popper's thread, just enough of it to return the next
 *   frame (speechface_stats.compute_mean_ms: its cost per 60 Hz frame). The library starts no thread.
 * Errors: functions returning a pointer return NULL, those returning int return -1; then
 *   speechface_last_error_code() says which kind (speechface_error) and speechface_last_error()
 *   what and where. Every call clears both when it succeeds. Nothing aborts or throws across this
 *   interface.
 * Versioned structs: each starts with struct_size; set it to sizeof the struct of the header you
 *   compiled with. The library reads and writes only the fields that fit in struct_size (an older
 *   caller's smaller struct), and only the fields it knows (a newer caller's larger one).
 */
#ifndef SPEECHFACE_H
#define SPEECHFACE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(_WIN32)
#define SPEECHFACE_API /* speechface.dll exports what speechface.def lists; calls go through its import library */
#elif defined(__GNUC__)
#define SPEECHFACE_API __attribute__((visibility("default")))
#else
#define SPEECHFACE_API
#endif

#define SPEECHFACE_MAX_PCS 64
#define SPEECHFACE_MAX_POINT_COORDS 192

/* What went wrong (speechface_last_error_code). */
typedef enum speechface_error {
  SPEECHFACE_OK = 0,
  SPEECHFACE_ERROR_ARGUMENT = 1,    /* a NULL, a value out of range, a struct_size too small */
  SPEECHFACE_ERROR_MODEL_FILE = 2,  /* a model file missing, unreadable, truncated or corrupt */
  SPEECHFACE_ERROR_NO_MEMORY = 3,
  SPEECHFACE_ERROR_STATE = 4,       /* not now: a push after speechface_stream_finish */
  SPEECHFACE_ERROR_INTERNAL = 5     /* a bug: please report it with the message */
} speechface_error;

/* The avatar controls, indices into speechface_frame.controls (ARKit blendshapes, then VRM visemes). */
enum {
  SPEECHFACE_JAW_OPEN, SPEECHFACE_MOUTH_CLOSE, SPEECHFACE_MOUTH_FUNNEL, SPEECHFACE_MOUTH_PUCKER,
  SPEECHFACE_MOUTH_STRETCH_LEFT, SPEECHFACE_MOUTH_STRETCH_RIGHT, SPEECHFACE_MOUTH_SMILE_LEFT, SPEECHFACE_MOUTH_SMILE_RIGHT,
  SPEECHFACE_MOUTH_LOWER_DOWN_LEFT, SPEECHFACE_MOUTH_LOWER_DOWN_RIGHT, SPEECHFACE_MOUTH_UPPER_UP_LEFT,
  SPEECHFACE_MOUTH_UPPER_UP_RIGHT,
  SPEECHFACE_VISEME_AA, SPEECHFACE_VISEME_IH, SPEECHFACE_VISEME_OU, SPEECHFACE_VISEME_EE, SPEECHFACE_VISEME_OH,
  SPEECHFACE_NUM_CONTROLS
};
/* Name sets for speechface_control_name. */
enum { SPEECHFACE_NAMES_ARKIT = 0, SPEECHFACE_NAMES_VRM1 = 1, SPEECHFACE_NAMES_VRM0 = 2 };

typedef struct speechface_model speechface_model;
typedef struct speechface_stream speechface_stream;

/* One 60 Hz pose, written by speechface_stream_pop. */
typedef struct speechface_frame {
  uint32_t struct_size;          /* sizeof(speechface_frame) */
  int64_t index;                 /* pose n */
  double pose_time_s;            /* n / 60: the stream time of the pose (delay-compensated) */
  double capture_time_s;         /* CLOCK_MONOTONIC seconds when the pose's own audio was pushed */
  double emit_time_s;            /* CLOCK_MONOTONIC seconds when the frame was popped */
  int32_t speech;                /* 1: frame energy above the speech threshold */
  double energy_db;              /* frame energy, dBFS */
  double aperture_mm;            /* upper minus lower lip, vertical (NaN if the model lacks them) */
  int32_t n_pcs, n_coords;       /* valid entries of pcs / points */
  double pcs[SPEECHFACE_MAX_PCS];                /* principal components (Eq. 8, smoothed) */
  double points[SPEECHFACE_MAX_POINT_COORDS];    /* point coordinates, mm, named by speechface_model_coord_name */
  int32_t has_controls;          /* 0 when the stream was made with controls off */
  float controls[SPEECHFACE_NUM_CONTROLS];       /* [0, 1]; 0 where the model cannot support a control */
} speechface_frame;

typedef struct speechface_options {
  uint32_t struct_size;          /* sizeof(speechface_options) */
  int32_t max_candidates;        /* softmax over the K nearest codewords (default 20; 0 = whole codebook) */
  double smoother_ms;            /* causal triangle length (100 ms: 2 frames of delay) */
  int32_t controls;              /* 1: compute the avatar controls (default), 0: leave them out */
  double speech_threshold_db;    /* speech flag and controls gate (-45 dBFS) */
  int32_t queue_blocks;          /* input queue, in blocks of up to 512 samples (512; 4 .. 65536) */
  int32_t low_latency;           /* 1: the low-latency preset (default 0): the held triangle, one frame
                                  * (16.7 ms) sooner; with speechface_model_builtin() also its twin
                                  * analysed with a 20 ms window (5 ms sooner). Since 0.4.0. */
} speechface_options;

/* The defaults (those of speechface_options_default): speechface_options o = SPEECHFACE_OPTIONS_INIT; */
#define SPEECHFACE_OPTIONS_INIT {(uint32_t)sizeof(speechface_options), 20, 100.0, 1, -45.0, 512, 0}
typedef struct speechface_stats {
  uint32_t struct_size;          /* sizeof(speechface_stats) */
  uint64_t frames_out;           /* frames popped */
  uint64_t audio_blocks_dropped; /* pushed while the input queue was full */
  int64_t samples_analysed;      /* 16 kHz samples analysed */
  double compute_mean_ms, compute_max_ms;  /* analysis per frame */
  double latency_p50_ms, latency_p99_ms;   /* push of a pose's audio -> its pop */
} speechface_stats;

SPEECHFACE_API const char* speechface_version(void);          /* "0.6.0" */
SPEECHFACE_API const char* speechface_last_error(void);       /* this thread's last error, "" if none */
SPEECHFACE_API int speechface_last_error_code(void);          /* a speechface_error; SPEECHFACE_OK if none */
SPEECHFACE_API const char* speechface_strerror(int code);     /* "bad argument", ...; never NULL */

SPEECHFACE_API speechface_model* speechface_model_builtin(void);           /* embedded in the library */
SPEECHFACE_API speechface_model* speechface_model_load(const char* path);  /* a .sfm file from `speechface train` */
/* A .sfm file's bytes (fetched, embedded, ...): validated as a file is; name says where they came from in
 * errors (NULL: "model bytes"). The bytes may be freed once this returns. */
SPEECHFACE_API speechface_model* speechface_model_load_memory(const void* bytes, size_t n_bytes, const char* name);
SPEECHFACE_API void speechface_model_free(speechface_model* model);        /* NULL is fine */
SPEECHFACE_API int speechface_model_n_coords(const speechface_model* model);
SPEECHFACE_API const char* speechface_model_coord_name(const speechface_model* model, int i);  /* "UL_z" ...; NULL out of range */
/* 1 if the model's points support control c (e.g. no lip corners: no width-based controls), else 0;
 * -1 for a NULL model or a control out of range. */
SPEECHFACE_API int speechface_model_supports_control(const speechface_model* model, int control);
/* The model that options.low_latency runs instead of this one: its twin analysed with a 20 ms window
 * (stem-pooled-20ms.sfm beside stem-pooled.sfm). speechface_model_builtin() has its own; a loaded
 * model may be given one (same points). The model takes ownership of twin (freed with it: do not
 * free it yourself), before any stream is made from the model. Since 0.5.0. */
SPEECHFACE_API int speechface_model_set_low_latency_twin(speechface_model* model, speechface_model* twin);
SPEECHFACE_API const char* speechface_control_name(int control, int name_set);  /* "jawOpen", "aa", "A"; "" if none */

/* Fills the fields that fit in options->struct_size with the defaults (set struct_size first). */
SPEECHFACE_API void speechface_options_default(speechface_options* options);
/* input_rate_hz: the rate of the samples you push (8000 .. 192000); resampled inside. options may
 * be NULL (the defaults). */
SPEECHFACE_API speechface_stream* speechface_stream_create(const speechface_model* model, double input_rate_hz,
                                                           const speechface_options* options);
/* Real-time safe. Mono float samples, any n (split into blocks inside). Returns 0, or 1 if some
 * were dropped (queue full; counted), -1 on a bad argument or after finish. */
SPEECHFACE_API int speechface_stream_push(speechface_stream* stream, const float* samples, size_t n);
/* Runs just enough of the analysis of what was pushed for the next frame; 1: a frame was written to
 * *out, 0: none ready yet (or, after finish, none left), -1: error. */
SPEECHFACE_API int speechface_stream_pop(speechface_stream* stream, speechface_frame* out);
/* One thread, no queue (a batch job, an audio thread that takes the frames itself, the browser
 * build): the n samples are analysed now and the frames they complete written to frames[0 .. the
 * count returned); -1 on error. frames[0].struct_size gives the struct's size (the array's stride).
 * max_frames must be at least speechface_stream_max_frames(stream, n) (else -1, nothing read).
 * After speechface_stream_finish, process(stream, NULL, 0, frames, max) returns the last frames.
 * A stream takes push/pop or process for life (the other then fails with SPEECHFACE_ERROR_STATE);
 * with process, speechface_stream_stats is called on that thread too. Real-time safe. Since 0.5.0. */
SPEECHFACE_API int speechface_stream_process(speechface_stream* stream, const float* samples, size_t n,
                                             speechface_frame* frames, size_t max_frames);
/* The most frames process() can return for n samples (n = 0: after finish, the last ones); -1 for a NULL stream. */
SPEECHFACE_API int speechface_stream_max_frames(const speechface_stream* stream, size_t n);
/* End of input: the rest is analysed (zero padding, as offline) and the smoother flushed; the
 * remaining frames then come out of speechface_stream_pop. No push after it (see Threads). */
SPEECHFACE_API int speechface_stream_finish(speechface_stream* stream);
/* Audio -> poppable frame, excluding your device buffer: resampler + half the analysis window +
 * smoother delay + compute. -1 for a NULL stream. */
SPEECHFACE_API double speechface_stream_latency_budget_ms(const speechface_stream* stream);
SPEECHFACE_API int speechface_stream_stats(const speechface_stream* stream, speechface_stats* out);  /* any thread */
SPEECHFACE_API void speechface_stream_destroy(speechface_stream* stream);  /* NULL is fine; no push or pop may be running */

#ifdef __cplusplus
}
#endif
#endif /* SPEECHFACE_H */
