#!/usr/bin/env python3
"""Writes the committed seed corpus of the fuzz targets (docs/reliability.md).

  make_corpus.py OUT_DIR MODEL...

OUT_DIR/model/ gets each MODEL (real models: `kestrel testmodel`, `kestrel export`) behind
model_fuzz.cc's selector byte, once running the least and once everything (a model over 64 KB
only the second), and, from the first one, hand-broken copies: truncated, a flipped weight byte, a changed file identifier, a root
offset past the end, nothing but the selector, an empty file. OUT_DIR/preprocess/ gets frames and
input transforms in the input layout of preprocess_fuzz.cc: each colour format, both resize
modes, explicit crops, a frame one byte short, an output one byte short, nonsense sizes.
OUT_DIR/frame_stream/ gets small streams (each pixel format, padded rows, with and without
poses, frame_count 0) and broken ones. The label-file targets (seven_scenes_pose,
seven_scenes_split, cambridge_labels, pose_list, camera_intrinsics) get lines in the real
files' formats (docs/datasets.md), with CRLF line ends, comments, and the errors their loaders
name: too few fields, non-numbers, non-unit quaternions, positions out of range.

  make_corpus.py --no-model OUT_DIR   writes every target's seeds but the model's.
"""
import os
import shutil
import struct
import sys


def write(path, data):
    with open(path, "wb") as f:
        f.write(data)


# model_fuzz.cc's selector byte (the input's first): what to run on a model that loads.
RUN_LEAST = 0x00  # one frame, sliding window, reference kernels
RUN_ALL_SLIDING = 0x2F  # 4 frames, Reset, a camera frame, optimised kernels compared
RUN_ALL_CARRIED = 0x3F  # the same with the LSTM state carried


LARGE_MODEL_BYTES = 64 * 1024  # a larger model is a seed once, running everything


def model_seeds(out_dir, models):
    """Each model twice (selector RUN_LEAST and everything on), then broken copies of the first."""
    os.makedirs(out_dir, exist_ok=True)
    for model in models:
        data = open(model, "rb").read()
        name = os.path.splitext(os.path.basename(model))[0]
        everything = RUN_ALL_CARRIED if "lstm" in name else RUN_ALL_SLIDING
        for selector in (RUN_LEAST, everything) if len(data) <= LARGE_MODEL_BYTES else (everything,):
            write(os.path.join(out_dir, "%s@%02x" % (name, selector)), bytes([selector]) + data)
    base = open(models[0], "rb").read()
    name = os.path.splitext(os.path.basename(models[0]))[0]
    least = bytes([RUN_LEAST])
    write(os.path.join(out_dir, name + "-truncated-half"), least + base[: len(base) // 2])
    write(os.path.join(out_dir, name + "-truncated-1"), least + base[:-1])
    flipped = bytearray(base)
    flipped[len(base) * 3 // 4] ^= 0x10  # inside the weights buffer, which fills the file's tail
    write(os.path.join(out_dir, name + "-weight-bit-flipped"), least + bytes(flipped))
    identifier = bytearray(base)
    identifier[4:8] = b"XXXX"  # the FlatBuffers file identifier
    write(os.path.join(out_dir, name + "-bad-identifier"), least + bytes(identifier))
    root = bytearray(base)
    root[0:4] = struct.pack("<I", len(base) + 64)
    write(os.path.join(out_dir, name + "-root-past-end"), least + bytes(root))
    write(os.path.join(out_dir, "selector-only"), least)
    write(os.path.join(out_dir, "empty"), b"")


RGB, BGR, GRAY = 0, 1, 2  # PixelFormat and ChannelOrder
WHOLE_VIEW, CENTER_CROP = 0, 1
CENTRED = -1


def frame_case(width, height, stride, fmt, order, mode, in_w, in_h, shorter=0, crop=(CENTRED, CENTRED),
               flags=0, short_by=0, multipliers=(512, 520, 530), offsets=(-65536, -60000, -70000)):
    channels = 1 if fmt == GRAY else 3
    size = stride * (height - 1) + width * channels if width > 0 and height > 0 else 0
    pixels = bytes((i * 29 + 7) & 0xFF for i in range(max(size, 0)))
    header = struct.pack("<iiiIBBBBiiiii3i3i", width, height, stride, max(size - short_by, 0), fmt, order, mode,
                         flags, in_w, in_h, shorter, crop[0], crop[1], *multipliers, *offsets)
    return header + pixels


def preprocess_seeds(out_dir):
    os.makedirs(out_dir, exist_ok=True)
    cases = {
        "rgb-whole-view": frame_case(23, 17, 23 * 3 + 5, RGB, RGB, WHOLE_VIEW, 8, 6),
        "bgr-to-rgb-whole-view": frame_case(31, 9, 31 * 3, BGR, RGB, WHOLE_VIEW, 12, 12),
        "rgb-to-bgr-upscale": frame_case(5, 4, 16, RGB, BGR, WHOLE_VIEW, 11, 9),
        "gray-to-gray": frame_case(16, 16, 16, GRAY, GRAY, WHOLE_VIEW, 8, 8),
        "rgb-to-gray": frame_case(20, 14, 60, RGB, GRAY, WHOLE_VIEW, 7, 5),
        "gray-to-rgb": frame_case(12, 10, 13, GRAY, RGB, WHOLE_VIEW, 6, 6),
        "center-crop": frame_case(40, 30, 120, BGR, BGR, CENTER_CROP, 10, 10, shorter=12),
        "explicit-crop": frame_case(40, 30, 120, RGB, RGB, CENTER_CROP, 10, 10, shorter=14, crop=(3, 1)),
        "crop-out-of-range": frame_case(40, 30, 120, RGB, RGB, CENTER_CROP, 10, 10, shorter=12, crop=(9, 0)),
        "frame-one-byte-short": frame_case(23, 17, 69, RGB, RGB, WHOLE_VIEW, 8, 6, short_by=1),
        "output-one-byte-short": frame_case(23, 17, 69, RGB, RGB, WHOLE_VIEW, 8, 6, flags=1),
        "stride-below-row": frame_case(23, 17, 60, RGB, RGB, WHOLE_VIEW, 8, 6),
        "negative-sizes": frame_case(-3, 17, -69, RGB, RGB, WHOLE_VIEW, -8, 6),
        "huge-input": frame_case(8, 8, 24, RGB, RGB, WHOLE_VIEW, 32767, 32767),
        "saturating-multipliers": frame_case(9, 9, 27, RGB, RGB, WHOLE_VIEW, 9, 9, multipliers=(2**31 - 1,) * 3,
                                             offsets=(-2**31,) * 3),
        "bad-enums": frame_case(9, 9, 27, 7, 9, 5, 9, 9),
        "short-header": struct.pack("<iii", 4, 4, 12),
    }
    for name, data in cases.items():
        write(os.path.join(out_dir, name), data)


def write_cases(out_dir, cases):
    os.makedirs(out_dir, exist_ok=True)
    for name, data in cases.items():
        write(os.path.join(out_dir, name), data.encode() if isinstance(data, str) else data)


def stream(width=4, height=3, fmt=RGB, stride=None, frames=2, declared=None, poses=True, header_bytes=96,
           record_header_bytes=72, rate=30.0, intrinsics=(5.0, 5.0, 1.5, 1.0), timestamps=None, flags=None,
           truncate=0):
    """A frame stream in the layout of docs/frame-stream.md."""
    channels = 1 if fmt == GRAY else 3
    stride = stride if stride is not None else width * channels
    header = b"KSTREAM\0" + struct.pack("<IIIIIIII", 1, header_bytes, width, height, fmt, stride,
                                         frames if declared is None else declared, record_header_bytes)
    header += struct.pack("<5d", rate, *intrinsics) + bytes(16)
    header += bytes(header_bytes - len(header))
    body = b""
    for i in range(frames):
        stamp = timestamps[i] if timestamps else i * 33333
        flag = flags[i] if flags else (1 if poses else 0)
        pose = struct.pack("<7d", 0.5 * i, -1.0, 2.0, 1.0, 0.0, 0.0, 0.0) if flag & 1 else bytes(56)
        record = struct.pack("<QII", stamp, flag, stride * height) + pose
        record += bytes(record_header_bytes - len(record))
        rows = b"".join(bytes((r * 7 + c + i) & 0xFF for c in range(width * channels)) + bytes(stride - width * channels)
                        for r in range(height))
        body += record + rows
    data = header + body
    return data[: len(data) - truncate] if truncate else data


def frame_stream_seeds(out_dir):
    write_cases(out_dir, {
        "rgb-two-frames": stream(),
        "bgr-padded-rows": stream(fmt=BGR, stride=16),
        "gray-no-poses": stream(fmt=GRAY, poses=False, frames=3),
        "frame-count-zero": stream(declared=0, frames=2),
        "longer-headers": stream(header_bytes=104, record_header_bytes=80),
        "truncated-record": stream(truncate=5),
        "truncated-header": stream()[:40],
        "timestamps-not-increasing": stream(timestamps=[5, 5]),
        "unknown-flag": stream(flags=[1, 2]),
        "non-unit-quaternion": stream()[:96] + struct.pack("<QII", 0, 1, 36) + struct.pack("<7d", 0, 0, 0, 1, 1, 0, 0)
        + bytes(36),
        "bad-magic": b"KSTREAX\0" + stream()[8:],
        "zero-focal-length": stream(intrinsics=(0.0, 5.0, 1.5, 1.0)),
        "one-extra-byte": stream() + b"\0",
        # frame_count * record_bytes wraps to 0 in 64 bits: 2^24 records of 2^40 bytes in a 96-byte file.
        "record-count-overflow": stream(width=100, height=16384, fmt=GRAY, stride=(2**40 - 2**31) // 16384,
                                        frames=0, declared=2**24, record_header_bytes=2**31),
        "empty": b"",
    })


SEVEN_SCENES_POSE = """9.349977999999999900e-01 9.127993099999999471e-02 -3.423691099999999765e-01 -1.826051200000000097e-01
-9.721673299999999962e-02 9.951527100000000514e-01 -1.684972100000000110e-04 -3.170452100000000217e-01
3.407254499999999853e-01 3.344323099999999688e-02 9.394279700000000011e-01 9.070304000000000144e-01
0.000000000000000000e+00 0.000000000000000000e+00 0.000000000000000000e+00 1.000000000000000000e+00
"""


def label_seeds(root):
    rows = SEVEN_SCENES_POSE.splitlines()
    write_cases(os.path.join(root, "seven_scenes_pose"), {
        "redkitchen-frame": SEVEN_SCENES_POSE,
        "crlf-and-blank-lines": "\r\n".join([rows[0], "", rows[1], rows[2], rows[3], ""]),
        "three-rows": "\n".join(rows[:3]) + "\n",
        "five-rows": SEVEN_SCENES_POSE + rows[3] + "\n",
        "three-numbers": "\n".join([rows[0], rows[1], "1 2 3", rows[3]]),
        "not-a-number": SEVEN_SCENES_POSE.replace("9.070304", "9.0x0304"),
        "reflection": "-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n",
        "position-out-of-range": "1 0 0 40000\n0 1 0 0\n0 0 1 -1e300\n0 0 0 1\n",
        "last-row-not-0001": "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n",
        "infinite": "1 0 0 inf\n0 1 0 0\n0 0 1 nan\n0 0 0 1\n",
        "empty": "",
    })
    write_cases(os.path.join(root, "seven_scenes_split"), {
        "train-split": "sequence1\nsequence3\nsequence4\nsequence5\nsequence8\nsequence10\n",
        "crlf": "sequence2\r\nsequence6\r\n\r\n",
        "two-per-line": "sequence1 sequence2\n",
        "not-a-sequence": "sequence1\nseq-02\n",
        "no-number": "sequence\n",
        "blank": "\n \t\n",
        "long-number": "sequence0000000000000000000000042\n",
        "empty": "",
    })
    header = "Visual Landmark Dataset V1\nImageFile, Camera Position [X Y Z W P Q R]\n\n"
    write_cases(os.path.join(root, "cambridge_labels"), {
        "great-court": header + "seq5/frame00065.png 28.599790 -1.151272 26.411840 0.806539 -0.005317 -0.591154 "
        "-0.002073\nseq5/frame00066.png 28.870700 -1.135044 27.176540 0.791274 -0.007840 -0.611407 -0.002209\n",
        "crlf": header.replace("\n", "\r\n") + "seq8/frame00064.png -151.4375 -1.722406 -174.1425 0.74452 -0.070854 "
        "0.659059 -0.079446\r\n",
        "bad-lines": header + "seq1/frame00001.png 1 2 3\nframe00002.png 1 2 3 1 0 0 0\nseq1/frameX.png 1 2 3 1 0 0 0\n"
        "seq1/frame00004.png 1 2 3 2 0 0 0\nseq1/frame00005.png 1e300 2 3 1 0 0 0\nseq1/frame00006.png a 2 3 1 0 0 0\n",
        "header-only": header,
        "short-header": "Visual Landmark Dataset V1\n",
        "empty": "",
    })
    write_cases(os.path.join(root, "pose_list"), {
        "with-depth-and-comment": "# image x y z qw qx qy qz [depth]\nseq-01/frame-000000.color.png 0.1 0.2 0.3 1 0 0 0 "
        "seq-01/frame-000000.depth.png\nseq-01/frame-000001.color.png 0.1 0.2 0.3 0 0 0 -1\n",
        "absolute-and-undigited": "/data/a.png 1 2 3 0.5 0.5 0.5 0.5\nb.png 1 2 3 -0.5 0.5 0.5 0.5\r\n",
        "bad-lines": "a/1.png 1 2 3\na/2.png 1 2 3 1 0 0 0 d.png extra\na/3.png 1 2 3 3 0 0 0\na/4.png 1 2 40000 1 0 0 0\n"
        "a/5.png 1 2 3 1 0 0 nan\n",
        "long-frame-number": "r/frame1234567890123456789012.png 1 2 3 1 0 0 0\n",
        "empty": "",
    })
    write_cases(os.path.join(root, "camera_intrinsics"), {
        "redkitchen-matrix": "5.850000000000000000e+02 0.000000000000000000e+00 3.200000000000000000e+02\n"
        "0.000000000000000000e+00 5.850000000000000000e+02 2.400000000000000000e+02\n"
        "0.000000000000000000e+00 0.000000000000000000e+00 1.000000000000000000e+00\n",
        "matrix-negative-focal": "-585 0 320\n0 585 240\n0 0 1\n",
        "matrix-short": "585 0 320\n0 585 240\n",
        "table": '{"cameras": [{"id": 1, "model": "PINHOLE", "width": 640, "height": 480, "params": [585, 585, 320, 240], '
        '"fx": 585, "fy": 585, "cx": 320, "cy": 240}], "images": {"../images/seq-01/frame-000000.color.jpg": 1}}',
        "table-radial": '{"cameras": [{"id": 2, "model": "SIMPLE_RADIAL", "width": 0, "height": 0, "params": [500, 320, '
        '240, 0.01], "fx": 500, "fy": 500, "cx": 320, "cy": 240}], "images": {"a.png": 2, "b.png": 3}}',
        "table-missing-field": '{"cameras": [{"id": 1, "model": "PINHOLE"}], "images": {}}',
        "table-wrong-types": '{"cameras": [{"id": "1", "model": 5, "width": 6.5, "height": -1, "params": [1], '
        '"fx": -1, "fy": 0, "cx": 1e400, "cy": null}], "images": []}',
        "empty": "",
    })


def main():
    args = sys.argv[1:]
    with_model = not (args and args[0] == "--no-model")
    if not with_model:
        args = args[1:]
    if len(args) < (2 if with_model else 1):
        sys.exit(__doc__)
    if with_model:
        model_seeds(os.path.join(args[0], "model"), args[1:])
    preprocess_seeds(os.path.join(args[0], "preprocess"))
    frame_stream_seeds(os.path.join(args[0], "frame_stream"))
    label_seeds(args[0])


if __name__ == "__main__":
    main()
