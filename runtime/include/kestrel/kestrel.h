/* Kestrel's C API: a thin layer over the C++ one (kestrel/model.h, kestrel/session.h) for C
 * programs and other languages' foreign-function interfaces. C99; no heap, no threads, no globals.
 *
 * Every object lives in memory the caller provides: ask its size, then pass the buffer (as
 * CMSIS-NN's *_get_buffer_size functions do). Buffers are KESTREL_ALIGNMENT-aligned.
 *
 *   kestrel_model* model;                        // model_memory: kestrel_model_object_size() bytes
 *   kestrel_model_load(model_memory, sizeof model_memory, bytes, size, &model, &status);
 *   size_t scratch_size = kestrel_session_scratch_size(model);
 *   size_t need;                                 // measured in scratch (which may be the buffer itself)
 *   kestrel_session_get_buffer_size(model, &options, buffer, scratch_size, &need, &status);
 *   kestrel_session* session;                    // buffer: need bytes, session object and arena
 *   kestrel_session_init(model, &options, buffer, need, &session, &status);
 *   kestrel_session_push(session, &frame, timestamp_us, &pose, &status);   // per frame
 *
 * Each function that can fail returns a kestrel_status_code and, when `status` is not NULL,
 * writes the code and a message that says what was wrong and where into it. The functions that
 * return no status take a handle that a successful load or init made (they do not check it).
 *
 * Threads (docs/integrating.md): a loaded model is immutable; several sessions on one model may
 * run at the same time on different threads. One session is used by one thread at a time.
 * The model bytes, the model's memory and each session's buffer must stay alive and unchanged
 * while a session on them is in use. Objects need no destruction: release the memory. */
#ifndef KESTREL_KESTREL_H_
#define KESTREL_KESTREL_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* Alignment of the model bytes, the model's memory and each session's buffer. */
#define KESTREL_ALIGNMENT 16
/* Capacity of kestrel_status.message, its terminating NUL included. */
#define KESTREL_MESSAGE_CAPACITY 200

typedef enum kestrel_status_code {
  KESTREL_OK = 0,
  KESTREL_INVALID_ARGUMENT = 1, /* a caller passed something unusable (NULL, bad size, bad frame) */
  KESTREL_INVALID_MODEL = 2,    /* the model bytes failed verification */
  KESTREL_CORRUPT_WEIGHTS = 3,  /* the weights' CRC does not match */
  KESTREL_UNSUPPORTED = 4,      /* a valid model asks for something this build cannot do */
  KESTREL_BUFFER_TOO_SMALL = 5, /* the caller's memory cannot hold the object or the plan */
  KESTREL_INTERNAL = 6,         /* a broken invariant inside the runtime */
  KESTREL_CORRUPT_MODEL = 7     /* the file's CRC does not match, the weights' does: damage outside them */
} kestrel_status_code;

typedef struct kestrel_status {
  kestrel_status_code code;
  char message[KESTREL_MESSAGE_CAPACITY]; /* "" when code is KESTREL_OK */
} kestrel_status;

/* "ok", "invalid argument", ...; "unknown" for a value outside the enum. */
const char* kestrel_status_code_name(kestrel_status_code code);

/* ---- Model: a verified, zero-copy view of the model file's bytes ---- */

typedef struct kestrel_model kestrel_model;

/* Bytes of memory kestrel_model_load needs for the model object. */
size_t kestrel_model_object_size(void);

/* Verifies `size` bytes at `data` (KESTREL_ALIGNMENT-aligned; read in place, not copied) and makes
 * a model object in `memory`. On success *model points into `memory`; on failure it is NULL. */
kestrel_status_code kestrel_model_load(void* memory, size_t memory_size, const uint8_t* data, size_t size,
                                       kestrel_model** model, kestrel_status* status);

/* The size a frame is resized to, and its channels (3: colour, 1: gray). */
void kestrel_model_input_shape(const kestrel_model* model, int32_t* width, int32_t* height, int32_t* channels);

/* Verifies the bytes the model views again, their CRCs included: KESTREL_CORRUPT_WEIGHTS when a
 * weight bit changed since the load, KESTREL_CORRUPT_MODEL when another byte did (a periodic check
 * between frames; costs about as much as the load). */
kestrel_status_code kestrel_model_reverify(const kestrel_model* model, kestrel_status* status);

/* ---- Session: camera frame in, pose out ---- */

typedef struct kestrel_session kestrel_session;

typedef enum kestrel_head_mode {
  /* the last window_length frames' features run through the LSTM cells each frame (training's view) */
  KESTREL_HEAD_SLIDING_WINDOW = 0,
  /* the LSTM cells' state carries from frame to frame until kestrel_session_reset */
  KESTREL_HEAD_CARRIED_STATE = 1
} kestrel_head_mode;

typedef enum kestrel_kernels {
  KESTREL_KERNELS_AUTO = 0, /* the fastest table this CPU runs */
  KESTREL_KERNELS_REFERENCE = 1,
  KESTREL_KERNELS_AVX2 = 2,
  KESTREL_KERNELS_AVX512_VNNI = 3,
  KESTREL_KERNELS_NEON = 4,
  KESTREL_KERNELS_NEON_DOT = 5
} kestrel_kernels;

/* The enum-valued fields are int32_t, so that any value a caller stores is defined behaviour in
 * the C++ layer too; one outside its enum fails with KESTREL_INVALID_ARGUMENT or
 * KESTREL_UNSUPPORTED and a message. */
typedef struct kestrel_session_options {
  int32_t head_mode;     /* a kestrel_head_mode */
  int32_t window_length; /* sliding window: frames; 0 = the model's sequence length */
  int32_t kernels;       /* a kestrel_kernels */
} kestrel_session_options;

/* The defaults: sliding window of the model's sequence length, KESTREL_KERNELS_AUTO. */
kestrel_session_options kestrel_session_default_options(void);

/* Bytes of scratch kestrel_session_get_buffer_size needs: never more than the buffer size it
 * reports, so the session's own buffer can serve as the scratch. */
size_t kestrel_session_scratch_size(const kestrel_model* model);

/* The bytes of the buffer a session with `options` on `model` needs (its object and its arena),
 * computed in `scratch`. `options` may be NULL for the defaults. */
kestrel_status_code kestrel_session_get_buffer_size(const kestrel_model* model, const kestrel_session_options* options,
                                                    void* scratch, size_t scratch_size, size_t* buffer_size,
                                                    kestrel_status* status);

/* Makes a session in `buffer` (at least the size kestrel_session_get_buffer_size reported) and
 * plans the model's tensors into it. On success *session points into `buffer`; on failure NULL. */
kestrel_status_code kestrel_session_init(const kestrel_model* model, const kestrel_session_options* options,
                                         void* buffer, size_t buffer_size, kestrel_session** session,
                                         kestrel_status* status);

/* kestrel::PixelFormat's values (kestrel/preprocess.h has the layouts and the YUV formula). */
typedef enum kestrel_pixel_format {
  KESTREL_PIXEL_RGB888 = 0,
  KESTREL_PIXEL_BGR888 = 1,
  KESTREL_PIXEL_GRAY8 = 2,
  KESTREL_PIXEL_NV12 = 3, /* Y plane in pixels, interleaved Cb Cr plane in chroma[0] (4:2:0) */
  KESTREL_PIXEL_NV21 = 4, /* as NV12, Cr Cb pairs */
  KESTREL_PIXEL_I420 = 5, /* Y plane in pixels, Cb plane in chroma[0], Cr plane in chroma[1] (4:2:0) */
  KESTREL_PIXEL_YUYV = 6, /* one plane: Y0 Cb Y1 Cr per two pixels (4:2:2) */
  KESTREL_PIXEL_UYVY = 7  /* one plane: Cb Y0 Cr Y1 per two pixels (4:2:2) */
} kestrel_pixel_format;

/* The colour matrix and range of a YUV frame (kestrel::YuvEncoding's values). */
typedef enum kestrel_yuv_encoding {
  KESTREL_YUV_BT601_LIMITED = 0,
  KESTREL_YUV_BT601_FULL = 1,
  KESTREL_YUV_BT709_LIMITED = 2,
  KESTREL_YUV_BT709_FULL = 3
} kestrel_yuv_encoding;

/* A plane of a planar YUV frame: row r starts at data + r * stride_bytes. */
typedef struct kestrel_plane {
  const uint8_t* data;
  size_t size_bytes;
  int32_t stride_bytes;
} kestrel_plane;

/* A camera frame: row r of the first plane starts at pixels + r * stride_bytes; size_bytes is the
 * buffer's size, at least stride_bytes * (height - 1) + width * bytes per pixel (3 for RGB888 and
 * BGR888, 2 for YUYV and UYVY, 1 for the others). NV12, NV21 and I420 put their chroma planes in
 * chroma (zero it for the other formats: `kestrel_frame frame = {0};`). */
typedef struct kestrel_frame {
  const uint8_t* pixels;
  size_t size_bytes;
  int32_t width;
  int32_t height;
  int32_t stride_bytes;
  int32_t format; /* a kestrel_pixel_format */
  kestrel_plane chroma[2];
  int32_t yuv_encoding; /* a kestrel_yuv_encoding; 0 (BT.601 limited range) when zeroed */
} kestrel_frame;

typedef struct kestrel_pose {
  float position[3];      /* camera centre in world coordinates, metres */
  float orientation[4];   /* unit quaternion (w, x, y, z) of the camera-to-world rotation, w >= 0 */
  int32_t raw[7];         /* the output tensor: x, y, z as Q15.16, then w, x, y, z as Q1.30 */
  int64_t timestamp_us;   /* the frame's timestamp as given to kestrel_session_push */
  uint32_t reset_counter; /* kestrel_session_reset calls since init */
  /* The model's held-out error variances; covariance_known = 0 (and zeros) when it has none. */
  int32_t covariance_known;
  float position_variance[3];    /* m^2 along the world frame's x, y, z */
  float orientation_variance[3]; /* rad^2 of the error rotation about the camera's x, y, z */
} kestrel_pose;

/* One frame taken at `timestamp_us` (microseconds, any epoch; the pose carries it):
 * preprocessing per the model's input spec, then the network. */
kestrel_status_code kestrel_session_push(kestrel_session* session, const kestrel_frame* frame, int64_t timestamp_us,
                                         kestrel_pose* pose, kestrel_status* status);

/* Zeroes the LSTM state, empties the sliding window and increments the reset counter. */
void kestrel_session_reset(kestrel_session* session);

#ifdef __cplusplus
}
#endif

#endif /* KESTREL_KESTREL_H_ */
