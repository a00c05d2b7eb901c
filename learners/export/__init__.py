"""Export a validated policy to dependency-free C99 or ONNX, and load the export as a policy.

``gait export POLICY --target c|onnx --out DIR`` (:mod:`learners.commands.export`) writes one
``.h`` + one ``.c`` per policy (C99, ``<math.h>`` only, no heap, no mutable global state, the
envelope compiled in as clamps, ``test_vectors.h``) or an ONNX graph for the torch MLPs, and a
README. :func:`learners.load` recognises an export folder (its ``export.json``) and returns an
:class:`ExportedPolicy` that runs the compiled C (ctypes) or the ONNX graph (onnxruntime), so
``gait replay DIR`` validates the code that ships. See docs/export.md.
"""

from learners.export.build import CFLAGS, Footprint, elf_sizes, footprint
from learners.export.loader import MANIFEST, ExportedPolicy, load_export, read_manifest
from learners.export.model import (
    FLAG_ACTION_BOUND,
    FLAG_INPUT_NONFINITE,
    FLAG_OUTPUT_NONFINITE,
    FLAG_RATE_LIMIT,
    FLAG_SAFE_RANGE,
    Envelope,
    ExportModel,
    apply_envelope,
    envelope_from_problem,
    export_model,
)
from learners.export.writer import TOLERANCE, ExportResult, export_policy

__all__ = [
    "CFLAGS",
    "FLAG_ACTION_BOUND",
    "FLAG_INPUT_NONFINITE",
    "FLAG_OUTPUT_NONFINITE",
    "FLAG_RATE_LIMIT",
    "FLAG_SAFE_RANGE",
    "MANIFEST",
    "TOLERANCE",
    "Envelope",
    "ExportModel",
    "ExportResult",
    "ExportedPolicy",
    "Footprint",
    "apply_envelope",
    "elf_sizes",
    "envelope_from_problem",
    "export_model",
    "export_policy",
    "footprint",
    "load_export",
    "read_manifest",
]
