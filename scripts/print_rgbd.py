"""Prints the RgbdFrames in a bag, decoded by Python's mcap-ros2-support from the bag's own
schema text (not by this project's code), and writes the first frame as a PNG
(colour beside false-colour depth).

    .venv/bin/python scripts/print_rgbd.py BAG.mcap [OUT.png]
"""
import struct
import sys
import zlib

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def write_png(path, rgb):
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[r].tobytes() for r in range(h))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def depth_to_rgb(mm):
    valid = mm > 0
    lo, hi = (np.percentile(mm[valid], [2, 98]) if valid.any() else (0, 1))
    t = np.clip((mm.astype(np.float64) - lo) / max(hi - lo, 1), 0, 1)
    rgb = np.stack([t, 1 - np.abs(2 * t - 1), 1 - t], axis=-1) * 255
    rgb[~valid] = 0
    return rgb.astype(np.uint8)


def main():
    path = sys.argv[1]
    png = sys.argv[2] if len(sys.argv) > 2 else None
    n = 0
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, frame in reader.iter_decoded_messages(topics=["/feeding/rgbd"]):
            c, d = frame.color, frame.depth
            mm = np.frombuffer(bytes(d.data), dtype="<u2").reshape(d.height, d.width)
            valid = mm[mm > 0]
            if n < 5 or n % 30 == 0:
                print(f"frame {n:4d} stamp {frame.header.stamp.sec}.{frame.header.stamp.nanosec:09d} "
                      f"colour {c.width}x{c.height} {c.encoding}, depth {d.encoding} "
                      f"{valid.min() if valid.size else 0}-{valid.max() if valid.size else 0} mm, "
                      f"fx {frame.camera_info.k[0]:.1f}")
            if n == 0 and png:
                rgb = np.frombuffer(bytes(c.data), np.uint8).reshape(c.height, c.width, 3)
                write_png(png, np.concatenate([rgb, depth_to_rgb(mm)], axis=1))
            n += 1
    print(f"{n} RgbdFrames in {path}")
    if png and n:
        print(f"first frame written to {png}")
    return 0 if n else 1


if __name__ == "__main__":
    sys.exit(main())
