"""`jaxstaple-trax` driven through the TraX protocol by the reference client (vot-trax's
trax.client.Client, over the stdin/stdout pipes the VOT toolkit uses)."""
from __future__ import annotations

import subprocess
import sys

import cv2
import numpy as np
import pytest

trax = pytest.importorskip("trax")
from trax import TraxException  # noqa: E402
from trax.client import Client  # noqa: E402
from trax.image import FileImage, ImageChannel, MemoryImage  # noqa: E402
from trax.region import Polygon, Rectangle  # noqa: E402

from jaxstaple.io.synthetic import make_sequence  # noqa: E402

ARGS = ["--tracker", "staple", "--set", "fixed_area=4096"]


def start(extra=()):
    proc = subprocess.Popen([sys.executable, "-m", "jaxstaple.integrations.trax_server", *ARGS, *extra],
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, bufsize=0)
    client = Client(stream=(proc.stdin.fileno(), proc.stdout.fileno()), timeout=120, log=lambda *a: None)
    return proc, client


def finish(proc, client=None):
    if client is not None:
        client.quit()
    try:
        return proc.wait(timeout=60)
    finally:
        for f in (proc.stdin, proc.stdout):
            f.close()


def test_one_sequence_through_trax_matches_track(tmp_path):
    import jaxstaple as js
    from jaxstaple import configs

    s = make_sequence(7, (96, 128), (20, 16), seed=3)
    paths = []
    for i, frame in enumerate(s.frames):
        p = tmp_path / f"{i + 1:08d}.png"                 # lossless: the server reads the same pixels
        cv2.imwrite(str(p), frame[..., ::-1])
        paths.append(str(p))
    want = js.track(configs.by_name("staple", fixed_area=4096.0), s.frames, s.boxes_xywh[0])

    proc, client = start()
    assert client.tracker_name == "jaxstaple-staple"
    assert {"rectangle", "polygon"} <= set(client.region_formats) and "path" in client.image_formats
    x, y, w, h = (float(v) for v in s.boxes_xywh[0])
    # a VOT polygon (4 corners of the box): its min/max box is the initial box
    poly = Polygon.create([(x, y), (x + w, y), (x + w, y + h), (x, y + h)])
    objs, _ = client.initialize({ImageChannel.COLOR: FileImage.create(paths[0])}, [(poly, {})], {})
    np.testing.assert_allclose(objs[0][0].bounds(), want[0], atol=1e-4)
    got = [objs[0][0].bounds()]
    for t, p in enumerate(paths[1:], start=1):
        image = MemoryImage.create(s.frames[t]) if t == 3 else FileImage.create(p)   # both image kinds
        objs, _ = client.frame({ImageChannel.COLOR: image}, {}, [])
        got.append(objs[0][0].bounds())
    np.testing.assert_allclose(np.array(got), want, atol=1e-3)
    # a re-initialisation (what a supervised VOT experiment sends after a failure) starts afresh
    objs, _ = client.initialize({ImageChannel.COLOR: FileImage.create(paths[2])},
                                [(Rectangle.create(*(float(v) for v in s.boxes_xywh[2])), {})], {})
    objs, _ = client.frame({ImageChannel.COLOR: FileImage.create(paths[3])}, {}, [])
    again = js.track(configs.by_name("staple", fixed_area=4096.0), s.frames[2:4], s.boxes_xywh[2])
    np.testing.assert_allclose(objs[0][0].bounds(), again[1], atol=1e-3)
    assert finish(proc, client) == 0


def test_unreadable_frame_ends_the_session_with_the_reason(tmp_path):
    proc, client = start()
    with pytest.raises(TraxException, match="cannot read the frame"):
        client.initialize({ImageChannel.COLOR: FileImage.create(str(tmp_path / "missing.jpg"))},
                          [(Rectangle.create(1, 1, 10, 10), {})], {})
    assert finish(proc) == 1
