"""The benchmarks' plots are drawn with Pillow (the test environment has no matplotlib):
a white canvas with the DejaVu font, which every plot starts from."""


def canvas(width: int, height: int, font_size: int = 12):
    """(image, draw, font) for a white `width` x `height` plot."""
    from PIL import Image, ImageDraw, ImageFont

    img = Image.new("RGB", (width, height), "white")
    try:
        font = ImageFont.truetype("/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", font_size)
    except OSError:
        font = ImageFont.load_default()
    return img, ImageDraw.Draw(img), font


def grouped_bars(path, groups, legend, title, width=720, height=380, bottom=50, font_size=13):
    """Bars on a 0..1 axis, one group per entry of ``groups`` ([(label lines, [(value,
    (low, high))...])]): each value a bar in the colour of its ``legend`` entry, with its
    interval as a black line (NaN values and bounds are left out)."""
    left, top = 60, 40
    img, d, font = canvas(width, height, font_size)
    y = lambda v: height - bottom - v * (height - bottom - top)  # noqa: E731
    for k in range(6):
        v = k / 5
        d.line([(left, y(v)), (width - 10, y(v))], fill=(225, 225, 225))
        d.text((10, y(v) - 7), f"{v:.1f}", fill="black", font=font)
    colours = [(60, 110, 200), (230, 140, 40), (90, 170, 90), (200, 60, 60)]
    slot = (width - left - 10) / max(len(groups), 1)
    for k, (lines, vals) in enumerate(groups):
        x0 = left + k * slot + slot * 0.1
        for j, (v, (lo, hi)) in enumerate(vals):
            if v != v:
                continue
            bx = x0 + j * slot * 0.27
            d.rectangle([bx, y(min(max(v, 0), 1)), bx + slot * 0.24, y(0)], fill=colours[j])
            if lo == lo and hi == hi:
                cx = bx + slot * 0.12
                d.line([(cx, y(min(hi, 1))), (cx, y(max(lo, 0)))], fill="black", width=2)
        for i, line in enumerate(lines):
            d.text((x0, height - bottom + 8 + (font_size + 2) * i), line, fill="black", font=font)
    d.text((left, 4), title, fill="black", font=font)
    step = (width - left) // max(len(legend), 1)
    for j, label in enumerate(legend):
        d.rectangle([left + j * step, 22, left + j * step + 12, 34], fill=colours[j])
        d.text((left + j * step + 18, 21), label, fill="black", font=font)
    img.save(path)
