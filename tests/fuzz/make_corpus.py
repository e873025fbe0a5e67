#!/usr/bin/env python3
"""Writes the committed seed corpus of the fuzz targets (docs/reliability.md).

  make_corpus.py OUT_DIR MODEL...

OUT_DIR/model/ gets each MODEL (real models: `kestrel testmodel`, `kestrel export`) and, from
the first one, hand-broken copies: truncated, a flipped weight byte, a changed file
identifier, a root offset past the end, an empty file. OUT_DIR/preprocess/ gets frames and
input transforms in the input layout of preprocess_fuzz.cc: each colour format, both resize
modes, explicit crops, a frame one byte short, an output one byte short, nonsense sizes.
"""
import os
import shutil
import struct
import sys


def write(path, data):
    with open(path, "wb") as f:
        f.write(data)


def model_seeds(out_dir, models):
    os.makedirs(out_dir, exist_ok=True)
    for model in models:
        shutil.copyfile(model, os.path.join(out_dir, os.path.basename(model)))
    base = open(models[0], "rb").read()
    name = os.path.splitext(os.path.basename(models[0]))[0]
    write(os.path.join(out_dir, name + "-truncated-half"), base[: len(base) // 2])
    write(os.path.join(out_dir, name + "-truncated-1"), base[:-1])
    flipped = bytearray(base)
    flipped[len(base) * 3 // 4] ^= 0x10  # inside the weights buffer, which fills the file's tail
    write(os.path.join(out_dir, name + "-weight-bit-flipped"), bytes(flipped))
    identifier = bytearray(base)
    identifier[4:8] = b"XXXX"  # the FlatBuffers file identifier
    write(os.path.join(out_dir, name + "-bad-identifier"), bytes(identifier))
    root = bytearray(base)
    root[0:4] = struct.pack("<I", len(base) + 64)
    write(os.path.join(out_dir, name + "-root-past-end"), bytes(root))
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


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    model_seeds(os.path.join(sys.argv[1], "model"), sys.argv[2:])
    preprocess_seeds(os.path.join(sys.argv[1], "preprocess"))


if __name__ == "__main__":
    main()
