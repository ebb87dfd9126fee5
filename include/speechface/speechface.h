/* speechface: speech in, 60 Hz face frames out (Arslan & Talkin, "Speech driven 3-D face point
 * trajectory synthesis"). The embeddable engine: no device, file or network library behind it.
 *
 *   sf_model*  model  = sf_model_builtin();                 // or sf_model_load("my.sfm")
 *   sf_stream* stream = sf_stream_create(model, 48000, NULL);
 *   audio thread:  sf_stream_push(stream, samples, n);      // mono float, any block size
 *   your thread:   sf_frame f; f.struct_size = sizeof f;
 *                  while (sf_stream_pop(stream, &f) == 1) use(&f);
 *   sf_stream_destroy(stream); sf_model_free(model);
 *
 * Units: seconds, Hz, millimetres (points, aperture), dBFS (energy); controls in [0, 1].
 * Threads: each stream has ONE pusher (typically the audio callback) and ONE popper (any other
 *   thread, or the same one); sf_stream_stats may be called from any thread. Streams are
 *   independent: many may run at once on many threads. Models are immutable once made and may be
 *   shared by any number of streams and threads.
 * Lifetimes: a model must outlive every stream made from it. A frame is a plain struct the caller
 *   owns. Strings returned by the library live as long as their model (names) or the process
 *   (sf_version, sf_control_name); sf_last_error's until the next call on that thread.
 * Real time: sf_stream_push never allocates, locks, blocks or logs; when the stream's queue is full
 *   the block is dropped and counted (sf_stats.audio_blocks_dropped). The analysis (resampling to
 *   16 kHz, LPC/LSF, the codebook weighting of Eq. 5-8, the causal smoother) runs inside
 *   sf_stream_pop, on the popper's thread (sf_stats.compute_mean_ms: its cost per 60 Hz frame).
 * Errors: functions returning a pointer return NULL, those returning int return -1; then
 *   sf_last_error() says what and where. Nothing aborts or throws across this interface.
 */
#ifndef SPEECHFACE_H
#define SPEECHFACE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#if defined(__GNUC__)
#define SF_API __attribute__((visibility("default")))
#else
#define SF_API
#endif

#define SF_MAX_PCS 64
#define SF_MAX_POINT_COORDS 192

/* The avatar controls, indices into sf_frame.controls (ARKit blendshapes, then VRM visemes). */
enum {
  SF_JAW_OPEN, SF_MOUTH_CLOSE, SF_MOUTH_FUNNEL, SF_MOUTH_PUCKER,
  SF_MOUTH_STRETCH_LEFT, SF_MOUTH_STRETCH_RIGHT, SF_MOUTH_SMILE_LEFT, SF_MOUTH_SMILE_RIGHT,
  SF_MOUTH_LOWER_DOWN_LEFT, SF_MOUTH_LOWER_DOWN_RIGHT, SF_MOUTH_UPPER_UP_LEFT, SF_MOUTH_UPPER_UP_RIGHT,
  SF_VISEME_AA, SF_VISEME_IH, SF_VISEME_OU, SF_VISEME_EE, SF_VISEME_OH,
  SF_NUM_CONTROLS
};
/* Name sets for sf_control_name. */
enum { SF_NAMES_ARKIT = 0, SF_NAMES_VRM1 = 1, SF_NAMES_VRM0 = 2 };

typedef struct sf_model sf_model;
typedef struct sf_stream sf_stream;

/* One 60 Hz pose. Versioned by size: set struct_size = sizeof(sf_frame) before sf_stream_pop; the
 * library fills the fields that fit (a newer library never writes past struct_size). */
typedef struct sf_frame {
  uint32_t struct_size;
  int64_t index;                 /* pose n */
  double pose_time_s;            /* n / 60: the stream time of the pose (delay-compensated) */
  double capture_time_s;         /* CLOCK_MONOTONIC seconds when the pose's own audio was pushed */
  double emit_time_s;            /* CLOCK_MONOTONIC seconds when the frame was popped */
  int32_t speech;                /* 1: frame energy above the speech threshold */
  double energy_db;              /* frame energy, dBFS */
  double aperture_mm;            /* upper minus lower lip, vertical (NaN if the model lacks them) */
  int32_t n_pcs, n_coords;       /* valid entries of pcs / points */
  double pcs[SF_MAX_PCS];        /* principal components (Eq. 8, smoothed) */
  double points[SF_MAX_POINT_COORDS];  /* point coordinates, mm, named by sf_model_coord_name */
  int32_t has_controls;          /* 0 when the stream was made with controls off */
  float controls[SF_NUM_CONTROLS];     /* [0, 1]; 0 where the model cannot support a control */
} sf_frame;

typedef struct sf_options {
  uint32_t struct_size;          /* sizeof(sf_options) */
  int32_t max_candidates;        /* softmax over the K nearest codewords (default 20; 0 = whole codebook) */
  double smoother_ms;            /* causal triangle length (100 ms: 2 frames of delay) */
  int32_t controls;              /* 1: compute the avatar controls (default), 0: leave them out */
  double speech_threshold_db;    /* speech flag and controls gate (-45 dBFS) */
  int32_t queue_blocks;          /* input queue, in blocks of up to 512 samples (512) */
} sf_options;

typedef struct sf_stats {
  uint32_t struct_size;          /* sizeof(sf_stats) */
  uint64_t frames_out;           /* frames popped */
  uint64_t frames_dropped;       /* analysed but not popped in time (frame queue full) */
  uint64_t audio_blocks_dropped; /* pushed while the input queue was full */
  int64_t samples_analysed;      /* 16 kHz samples analysed */
  double compute_mean_ms, compute_max_ms;  /* analysis per frame */
  double latency_p50_ms, latency_p99_ms;   /* push of a pose's audio -> its pop */
} sf_stats;

SF_API const char* sf_version(void);   /* "0.2.0" */
SF_API const char* sf_last_error(void); /* this thread's last error, "" if none */

SF_API sf_model* sf_model_builtin(void);            /* embedded in the library; never NULL unless out of memory */
SF_API sf_model* sf_model_load(const char* path);   /* a .sfm file from `speechface train` */
SF_API void sf_model_free(sf_model* model);         /* NULL is fine */
SF_API int sf_model_n_coords(const sf_model* model);
SF_API const char* sf_model_coord_name(const sf_model* model, int i);  /* "UL_z" ...; NULL out of range */
/* 1 if the model's points support control c (e.g. no lip corners: no width-based controls). */
SF_API int sf_model_supports_control(const sf_model* model, int control);
SF_API const char* sf_control_name(int control, int name_set);  /* "jawOpen", "aa", "A"; "" if none */

SF_API void sf_options_default(sf_options* options);  /* sets struct_size and the defaults */
/* input_rate_hz: the rate of the samples you push (8000 .. 192000); resampled inside. options may
 * be NULL (the defaults). */
SF_API sf_stream* sf_stream_create(const sf_model* model, double input_rate_hz, const sf_options* options);
/* Real-time safe. Mono float samples, any n (split into blocks inside). Returns 0, or 1 if some
 * were dropped (queue full), -1 on a bad argument. */
SF_API int sf_stream_push(sf_stream* stream, const float* samples, size_t n);
/* Runs the analysis of what was pushed; 1: a frame was written to *out, 0: none ready yet, -1: error. */
SF_API int sf_stream_pop(sf_stream* stream, sf_frame* out);
/* End of input: analyse the rest (zero padding, as offline) and flush the smoother; the remaining
 * frames then come out of sf_stream_pop. No push after it. */
SF_API int sf_stream_finish(sf_stream* stream);
/* Audio -> poppable frame, excluding your device buffer: resampler + half the analysis window +
 * smoother delay + compute. */
SF_API double sf_stream_latency_budget_ms(const sf_stream* stream);
SF_API int sf_stream_stats(const sf_stream* stream, sf_stats* out);  /* any thread */
SF_API void sf_stream_destroy(sf_stream* stream);  /* NULL is fine; no push or pop may be running */

#ifdef __cplusplus
}
#endif
#endif /* SPEECHFACE_H */
