"""Host-side input and output shared by every layer above the core (no JAX here).

`errors` (UserError, DatasetError, one_line), `validation` (frames and boxes checked at the API),
`listing` (which files of a folder are frames), `frames` (decoding images, videos and globs),
`staging` (files written atomically, never over what exists), `progress`, `interrupts` (Ctrl-C and
SIGTERM), `render` (boxes drawn onto frames), `synthetic` (deterministic test sequences).
"""
