#!/usr/bin/env python3
"""A screenshot of the real Rerun viewer (`rerun FILE --screenshot-to SHOT.png`) as a user
would judge it:

    check_screenshot.py SHOT.png VIEWS

- not blank: many colours and contrast;
- the 3-D views fill a large part of it: the viewer's 3-D views have a lit, coloured
  background (a gradient, the largest channel at least 30 of 255) while its panels, time
  series and chrome are near black; a 3-D view is a run of adjacent columns that are lit over
  at least 80 % of the middle of the window, and not a neutral grey separator line. VIEWS = 1 (a bundle: one 3-D view at least 45 % of the
  width) or 2 (a comparison: two side by side, together at least 80 % of the width);
- the views show something: inside them, at least 0.5 % of the pixels are drawn content
  (saturated colours of trails, or the light grey of the robot and the object).

Needs numpy and Pillow (both come with the PyPI rerun-sdk). Prints the numbers; exits 1 with
a message on the first failure.
"""
import sys


def fail(msg):
    print(f"check_screenshot: {msg}", file=sys.stderr)
    sys.exit(1)


def runs(flags):
    """The `(start, length)` of each run of True in `flags`."""
    out, start = [], None
    for i, f in enumerate(list(flags) + [False]):
        if f and start is None:
            start = i
        elif not f and start is not None:
            out.append((start, i - start))
            start = None
    return out


def main():
    if len(sys.argv) != 3 or sys.argv[2] not in ("1", "2"):
        fail("usage: check_screenshot.py SHOT.png 1|2")
    path, views = sys.argv[1], int(sys.argv[2])
    try:
        import numpy as np
        from PIL import Image
    except ImportError as e:
        fail(f"numpy and Pillow are needed ({e})")
    a = np.asarray(Image.open(path).convert("RGB")).astype(np.int32)
    h, w, _ = a.shape
    grey = a.mean(axis=2)
    colours = len(np.unique(a.reshape(-1, 3) @ np.array([65536, 256, 1])))
    if colours < 1000 or grey.std() < 10:
        fail(f"{path}: blank ({colours} colours, contrast {grey.std():.1f})")
    middle = a[int(0.05 * h):int(0.92 * h)]
    lit = middle.max(axis=2) >= 30
    neutral = middle.max(axis=2) - middle.min(axis=2) < 8
    # A separator between two views is a neutral grey line, lit but of no colour.
    column = (lit.mean(axis=0) >= 0.8) & (neutral.mean(axis=0) < 0.9)
    found = sorted((n for _, n in runs(column)), reverse=True)[:views]
    widths = [n / w for n in found]
    if views == 1 and (not widths or widths[0] < 0.45):
        fail(f"{path}: no 3-D view of at least 45 % of the width (widest {widths})")
    if views == 2 and (len(widths) < 2 or sum(widths) < 0.8 or min(widths) < 0.3):
        fail(f"{path}: not two 3-D views side by side over 80 % of the width ({widths})")
    spans = sorted(runs(column), key=lambda r: -r[1])[:views]
    drawn = 0.0
    for start, n in spans:
        region = middle[:, start:start + n]
        spread = region.max(axis=2) - region.min(axis=2)
        light = region.min(axis=2) >= 150
        drawn = max(drawn, float(((spread >= 80) | light).mean()))
    if drawn < 0.005:
        fail(f"{path}: the 3-D views show nothing ({drawn:.4f} of their pixels drawn)")
    print(f"{path}: {w}x{h}, {colours} colours; {views} 3-D view(s) over "
          f"{', '.join(f'{x:.0%}' for x in widths)} of the width, {drawn:.1%} of a view drawn")


if __name__ == "__main__":
    main()
