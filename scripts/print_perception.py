"""Prints what the perception graph saw in a bag, decoded by Python's mcap-ros2-support
from the bag's own schema text (not by this project's code): for the last
/feeding/food_items/scored message, one line per item (id, food, environment, best action
and its predicted success), a count of scored messages, and the last /feeding/debug_image
written as a PNG.

    .venv/bin/python scripts/print_perception.py BAG.mcap [OUT.png]
"""
import sys

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from print_rgbd import write_png

ENV = {0: "UNKNOWN", 1: "ISOLATED", 2: "WALL", 3: "STACK"}
ACTIONS = ["VS0", "VS90", "TV0", "TV90", "TA0", "TA90"]


def main():
    if len(sys.argv) < 2:
        print(__doc__)
        return 2
    scored, debug, n = None, None, 0
    with open(sys.argv[1], "rb") as f:
        for _schema, channel, _message, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/feeding/food_items/scored", "/feeding/debug_image"]):
            if channel.topic == "/feeding/food_items/scored":
                scored, n = msg, n + 1
            else:
                debug = msg
    if scored is None:
        print("no /feeding/food_items/scored in the bag")
        return 1
    print(f"{n} scored item lists; the last ({len(scored.items)} items, plate found: {scored.plate.found}):")
    for i in scored.items:
        rates = list(i.success_rates)
        if len(rates) == 6:
            k = int(np.argmax(rates))
            best = f"best {ACTIONS[k]} {rates[k]:.2f}"
        else:
            best = "not scored"
        print(f"  {i.id:>8}  {i.label:<14} {ENV.get(i.environment, i.environment):<9} {best}"
              f"  at ({i.pose.position.x:+.3f}, {i.pose.position.y:+.3f}, {i.pose.position.z:.3f}) m")
    if debug is not None and len(sys.argv) > 2:
        px = np.frombuffer(bytes(debug.data), np.uint8).reshape(debug.height, debug.width, 3)
        write_png(sys.argv[2], px)
        print(f"debug image written to {sys.argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
