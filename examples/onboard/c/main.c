/* Kestrel from C: loads a model file, runs camera frames through one session, prints the poses.
 *
 *   kestrel_example_c MODEL [FRAMES]                  synthetic 320x240 gradient frames (default 5)
 *   kestrel_example_c MODEL FRAMES RGB WIDTH HEIGHT   a raw RGB888 image file, FRAMES times
 *
 * Everything the runtime uses is memory this program owns, sized by asking the runtime.
 *
 * Built with -DKESTREL_EXAMPLE_EMBEDDED_MODEL and a file from `kestrel export --c-array`, it runs
 * the model compiled into it (read in place from .rodata, as firmware would) and MODEL only
 * names it. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "kestrel/kestrel.h"

#ifdef KESTREL_EXAMPLE_EMBEDDED_MODEL
extern const unsigned char kestrel_model_bytes[];
extern const size_t kestrel_model_bytes_size;
#endif

/* malloc'd memory rounded up to KESTREL_ALIGNMENT (C99 has no aligned_alloc). */
typedef struct aligned_buffer {
  void* block;
  uint8_t* data;
} aligned_buffer;

static int aligned_buffer_make(aligned_buffer* buffer, size_t size) {
  buffer->block = malloc(size + KESTREL_ALIGNMENT);
  if (buffer->block == NULL) return 0;
  buffer->data = (uint8_t*)(((uintptr_t)buffer->block + KESTREL_ALIGNMENT - 1) / KESTREL_ALIGNMENT * KESTREL_ALIGNMENT);
  return 1;
}

/* The whole file into aligned memory; returns its size, 0 on failure. */
static size_t read_file(const char* path, aligned_buffer* buffer) {
  FILE* file = fopen(path, "rb");
  long size;
  size_t got = 0;
  if (file == NULL) return 0;
  if (fseek(file, 0, SEEK_END) == 0 && (size = ftell(file)) > 0 && fseek(file, 0, SEEK_SET) == 0 &&
      aligned_buffer_make(buffer, (size_t)size)) {
    got = fread(buffer->data, 1, (size_t)size, file);
    if (got != (size_t)size) got = 0;
  }
  fclose(file);
  return got;
}

/* A diagonal colour gradient that shifts with the frame number. */
static void gradient(uint8_t* pixels, int32_t width, int32_t height, int frame) {
  int32_t x, y;
  for (y = 0; y < height; ++y) {
    for (x = 0; x < width; ++x) {
      uint8_t* p = pixels + ((size_t)y * (size_t)width + (size_t)x) * 3;
      p[0] = (uint8_t)((x + 4 * frame) * 255 / (width + 4 * frame));
      p[1] = (uint8_t)(y * 255 / height);
      p[2] = (uint8_t)(((x + y) / 2 + 8 * frame) & 0xFF);
    }
  }
}

static int fail(const char* what, const kestrel_status* status) {
  fprintf(stderr, "%s: %s: %s\n", what, kestrel_status_code_name(status->code), status->message);
  return 1;
}

int main(int argc, char** argv) {
  aligned_buffer model_bytes = {NULL, NULL}, model_memory, session_buffer, pixels;
  const uint8_t* model_data;
  kestrel_model* model = NULL;
  kestrel_session* session = NULL;
  kestrel_session_options options = kestrel_session_default_options();
  kestrel_status status;
  kestrel_frame frame = {0}; /* zeroed: no chroma planes, BT.601 limited range for YUV */
  kestrel_pose pose;
  size_t model_size, scratch_size, buffer_size = 0;
  int32_t input_width, input_height, input_channels;
  int frames = argc > 2 ? atoi(argv[2]) : 5;
  int k;

  if (argc != 2 && argc != 3 && argc != 6) {
    fprintf(stderr, "usage: %s MODEL [FRAMES [RGB_FILE WIDTH HEIGHT]]\n", argv[0]);
    return 2;
  }
#ifdef KESTREL_EXAMPLE_EMBEDDED_MODEL
  model_data = kestrel_model_bytes;
  model_size = kestrel_model_bytes_size;
#else
  model_size = read_file(argv[1], &model_bytes);
  if (model_size == 0) {
    fprintf(stderr, "cannot read %s\n", argv[1]);
    return 1;
  }
  model_data = model_bytes.data;
#endif
  if (!aligned_buffer_make(&model_memory, kestrel_model_object_size())) return 1;
  if (kestrel_model_load(model_memory.data, kestrel_model_object_size(), model_data, model_size, &model, &status) !=
      KESTREL_OK) {
    return fail(argv[1], &status);
  }
  kestrel_model_input_shape(model, &input_width, &input_height, &input_channels);

  /* Ask, then provide: the session buffer is also the scratch that measures it. */
  scratch_size = kestrel_session_scratch_size(model);
  if (!aligned_buffer_make(&session_buffer, scratch_size)) return 1;
  if (kestrel_session_get_buffer_size(model, &options, session_buffer.data, scratch_size, &buffer_size, &status) !=
      KESTREL_OK) {
    return fail("measure", &status);
  }
  free(session_buffer.block);
  if (!aligned_buffer_make(&session_buffer, buffer_size)) return 1;
  if (kestrel_session_init(model, &options, session_buffer.data, buffer_size, &session, &status) != KESTREL_OK) {
    return fail("session", &status);
  }
  printf("model %s: %zu bytes, input %dx%dx%d, session buffer %zu bytes\n", argv[1], model_size, (int)input_width,
         (int)input_height, (int)input_channels, buffer_size);

  frame.width = argc == 6 ? atoi(argv[4]) : 320;
  frame.height = argc == 6 ? atoi(argv[5]) : 240;
  frame.stride_bytes = frame.width * 3;
  frame.format = KESTREL_PIXEL_RGB888;
  if (argc == 6) {
    frame.size_bytes = read_file(argv[3], &pixels);
    if (frame.size_bytes == 0) {
      fprintf(stderr, "cannot read %s\n", argv[3]);
      return 1;
    }
  } else {
    frame.size_bytes = (size_t)frame.width * (size_t)frame.height * 3;
    if (!aligned_buffer_make(&pixels, frame.size_bytes)) return 1;
  }
  frame.pixels = pixels.data;

  for (k = 0; k < frames; ++k) {
    if (argc != 6) gradient(pixels.data, frame.width, frame.height, k);
    /* The frame's capture time in microseconds (here: 30 frames per second from 0). */
    if (kestrel_session_push(session, &frame, (int64_t)k * 33333, &pose, &status) != KESTREL_OK) {
      return fail("push", &status);
    }
    printf("frame %d at %lld us: position %.4f %.4f %.4f m, orientation (w x y z) %.5f %.5f %.5f %.5f\n", k,
           (long long)pose.timestamp_us, pose.position[0], pose.position[1], pose.position[2], pose.orientation[0],
           pose.orientation[1], pose.orientation[2], pose.orientation[3]);
  }
  free(pixels.block);
  free(session_buffer.block);
  free(model_memory.block);
  free(model_bytes.block);
  return 0;
}
