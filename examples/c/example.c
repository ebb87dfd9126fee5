/* speechface C example, in the style of RNNoise's: raw mono float32 little-endian PCM at RATE Hz
 * on stdin -> one line per 60 Hz frame: frame index, pose time (s), lip aperture (mm), jawOpen.
 *
 *   example 16000 < speech.f32
 *
 * Build against an installed speechface: cmake (find_package(speechface CONFIG)) or
 *   cc example.c $(pkg-config --cflags --libs speechface) -o example
 */
#include <speechface/speechface.h>
#include <stdio.h>
#include <stdlib.h>
#ifdef _WIN32
#include <fcntl.h>
#include <io.h>
#endif

#define BLOCK 256

static void print_frame(const speechface_frame* f) {
  printf("%lld %.6f %.4f %.4f\n", (long long)f->index, f->pose_time_s, f->aperture_mm,
         f->has_controls ? f->controls[SPEECHFACE_JAW_OPEN] : 0.0f);
}

int main(int argc, char** argv) {
  if (argc != 2) {
    fprintf(stderr, "usage: %s RATE < audio.f32   (mono float32 little-endian PCM at RATE Hz)\n", argv[0]);
    return 2;
  }
  const double rate = atof(argv[1]);
#ifdef _WIN32
  _setmode(_fileno(stdin), _O_BINARY); /* Windows opens stdin as text: bytes 0x1a and \r\n would not pass */
#endif
  speechface_model* model = speechface_model_builtin();
  if (!model) {
    fprintf(stderr, "example: %s\n", speechface_last_error());
    return 1;
  }
  speechface_stream* stream = speechface_stream_create(model, rate, NULL);
  if (!stream) {
    fprintf(stderr, "example: %s\n", speechface_last_error());
    speechface_model_free(model);
    return 1;
  }
  fprintf(stderr, "example: speechface %s, latency budget %.1f ms (plus your device buffer)\n", speechface_version(),
          speechface_stream_latency_budget_ms(stream));

  float block[BLOCK];
  speechface_frame frame;
  frame.struct_size = sizeof frame;
  size_t n;
  while ((n = fread(block, sizeof block[0], BLOCK, stdin)) > 0) {
    speechface_stream_push(stream, block, n);             /* what an audio callback would do */
    while (speechface_stream_pop(stream, &frame) == 1) print_frame(&frame);
  }
  speechface_stream_finish(stream);                       /* end of input: the last frames */
  while (speechface_stream_pop(stream, &frame) == 1) print_frame(&frame);

  speechface_stats stats;
  stats.struct_size = sizeof stats;
  speechface_stream_stats(stream, &stats);
  fprintf(stderr, "example: %llu frames, %llu audio blocks dropped\n", (unsigned long long)stats.frames_out,
          (unsigned long long)stats.audio_blocks_dropped);
  speechface_stream_destroy(stream);
  speechface_model_free(model);
  return 0;
}
