"""The tests compile with XLA:CPU options of their own (tests/conftest.py, TEST_XLA_FLAGS: faster compiles);
this checks that the tests still look at the numbers users get: tracking under those options gives, byte for
byte, the boxes that a fresh process compiling with XLA's defaults gives (no persistent cache, so nothing
compiled under the tests' flags is read back), and the confidences to float32 rounding."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
from _fixtures import SMALL_64

# ours_occlusion's step (Staple's translation, scale and colour parts, the confidence gate, and the re-detection
# (MFO) run on the occluded frames) at the geometry (SMALL_64) and frame size (96 x 128) most tracking tests use
RUN = """
import json, sys, numpy as np, jaxstaple as js
from jaxstaple.io.synthetic import Occlusion, make_sequence
seq = make_sequence(40, (96, 128), (20, 16), seed=11, speed=1.2, occlusion=Occlusion(20, 30, (14.0, 26.0)))
boxes, outs = js.track(js.configs.ours_occlusion(**json.loads(sys.argv[1])), seq.frames, seq.boxes_xywh[0],
                      return_outputs=True)
out = {f: np.stack([np.asarray(getattr(o, f)) for o in outs]) for f in ("apce", "fmax", "mfo_fitness")}
row = {k: np.asarray(v).tobytes().hex() for k, v in [("boxes", boxes), *out.items()]}
row.update(redetected=int(sum(bool(o.redetected) for o in outs)),
           accepted=int(sum(bool(o.redetect_accepted) for o in outs)))
print(json.dumps(row))
"""


def _run(env: dict) -> dict:
    proc = subprocess.run([sys.executable, "-c", RUN, json.dumps(SMALL_64)], env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.mark.e2e       # two fresh processes, two compiles of the whole step (~50 s on 2 cores)
def test_the_tests_compile_flags_change_no_box():
    flags = os.environ.get("XLA_FLAGS", "").split()
    if os.environ.get("JAXSTAPLE_TEST_FAST_COMPILE", "1") == "0":
        pytest.skip("JAXSTAPLE_TEST_FAST_COMPILE=0: the session compiles with XLA's defaults (nothing to compare)")
    ours = os.environ.get("JAXSTAPLE_TEST_XLA_FLAGS", "").split()      # tests/conftest.py, TEST_XLA_FLAGS
    assert ours and all(f in flags for f in ours), f"the session's XLA_FLAGS {flags} lack the tests' flags {ours}"
    defaults = {k: v for k, v in os.environ.items() if not k.startswith(("JAX_COMPILATION_CACHE", "JAX_PERSISTENT"))}
    defaults["XLA_FLAGS"] = " ".join(f for f in flags if f not in ours)
    defaults["JAX_ENABLE_COMPILATION_CACHE"] = "false"
    got, want = _run(dict(os.environ)), _run(defaults)       # the tests' flags, XLA's defaults
    # the case must reach the re-detection, or the comparison leaves the MFO's code untested
    assert want["redetected"] > 0
    assert got["boxes"] == want["boxes"], "the tests' XLA flags change the boxes"
    assert (got["redetected"], got["accepted"]) == (want["redetected"], want["accepted"])
    for key in ("apce", "fmax", "mfo_fitness"):
        a, b = (np.frombuffer(bytes.fromhex(x[key]), np.float32) for x in (got, want))
        # another code generator sums the response map (APCE's mean square, up to 64 x 64 terms) in another
        # order: APCE and Fmax measured <= 1.1e-6 relative (on two CPUs, with and without AVX-512); 1e-5 is
        # ten times that and far below any decision's margin. MFO's best fitness is those last bits carried
        # through 25 spiral iterations of 25 moths on the fitness map: measured 4e-6 absolute on an AVX-512
        # CPU and 3.1e-5 (4.0e-5 relative) on an AVX2 one; 5e-4 absolute is the bound the twin parity suite
        # gives the same amplification (tests/reference/test_parity_redetect.py, _PLUS_OUTPUT_TOL)
        rtol, atol = (0.0, 5e-4) if key == "mfo_fitness" else (1e-5, 0.0)
        np.testing.assert_allclose(a, b, rtol=rtol, atol=atol, equal_nan=True, err_msg=key)
