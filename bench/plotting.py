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
