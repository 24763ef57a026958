"""The pure-JAX tracker for ONE sequence: state pytrees, config, and every jitted step part.

`tracker` (init / locate / redetect_phase / finish over `TrackerState`), `config` (StapleConfig, the
static part `StaticConfig` and the traced numbers `TrackerParams`), `geometry` (static shapes),
`subwindow`, `dcf`, `scale`, `confidence`, `fusion`, `redetect`, `mfo`, `schedules` and `features/`.
Nothing here imports another layer of jaxstaple (tests/project/test_layers.py); `jaxstaple.reference` holds
the NumPy twin of each module, name for name. `config`, `schedules`, `features.channels` and
`features.color_names_table` import no JAX (the twins use them).
"""
