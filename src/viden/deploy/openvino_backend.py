"""The runner's OpenVINO backend: the artifact's ONNX graphs, as OpenVINO IR, in OpenVINO's CPU plugin.

The IR is converted from ``encoder.onnx`` / ``planner.onnx`` and cached in the artifact folder by
:func:`viden.deploy.artifact.ir_graphs`. Precision is a compile option, not part of the IR (:data:`PRECISIONS`):
``fp32`` (the default; within 1e-4 of eager PyTorch) or ``bf16`` (OpenVINO's inference precision hint: matrix
products, convolutions and most elementwise work in bfloat16, native on CPUs with AVX-512 BF16 or AMX,
emulated with AVX-512 elsewhere; refused on a CPU without AVX-512, where the plugin would run float32 instead).
Needs numpy and openvino only, like the ONNX Runtime backend.

Importing ``openvino`` sends a usage event to Intel (the ``openvino_telemetry`` package it installs) unless
``OPENVINO_TELEMETRY_OPTOUT=1``: :func:`import_openvino`, which the project's code imports it through, sets that
variable when it is unset, so that a robot's runner and the tests send nothing (set it to 0 to allow it).
"""

from __future__ import annotations

import os

import numpy as np

from viden.deploy.backends import ENCODER_INPUTS, ENCODER_OUTPUTS, PLANNER_INPUTS, PLANNER_OUTPUTS, check_planner_inputs

PRECISIONS = {"fp32": "f32", "bf16": "bf16"}
"""The ``precision`` option -> OpenVINO's inference precision hint."""


def import_openvino():
    """The ``openvino`` module, imported with its telemetry off unless the environment says otherwise."""
    os.environ.setdefault("OPENVINO_TELEMETRY_OPTOUT", "1")
    import openvino

    return openvino


def compile_graph(core, model, threads: int, precision: str):
    """An ``openvino.Model`` compiled for this CPU: latency hint (one stream), ``threads`` threads, ``precision``
    ("fp32" / "bf16"), OpenVINO's thread pinning off."""
    import openvino.properties as props
    import openvino.properties.hint as hints

    if precision not in PRECISIONS:
        raise ValueError(f"precision={precision!r}: expected one of {sorted(PRECISIONS)}")
    config = {
        hints.performance_mode: hints.PerformanceMode.LATENCY,
        props.inference_num_threads: int(threads),
        hints.inference_precision: PRECISIONS[precision],
        hints.enable_cpu_pinning: False,  # see the class docstring
    }
    compiled = core.compile_model(model, "CPU", config)
    ran = compiled.get_property(hints.inference_precision).get_type_name()  # "f32", "bf16"
    if precision == "bf16" and ran != "bf16":  # the plugin falls back to float32 without telling
        raise ValueError(
            f"precision='bf16': OpenVINO's CPU plugin compiled {ran} on this CPU (its capabilities: "
            f"{', '.join(core.get_property('CPU', 'OPTIMIZATION_CAPABILITIES'))}; bfloat16 needs AVX-512 or AMX): "
            "use precision=fp32"
        )
    return compiled


class OpenVinoBackend:
    """The artifact's encoder and planner graphs in OpenVINO's CPU plugin.

    Args:
        encoder: the encoder graph (an ``openvino.Model``: ``viden.deploy.artifact.ir_graphs``), one frame per run.
        planner: the planner graph, batch K as exported.
        threads: inference threads of the planner.
        precision: "fp32" or "bf16" (:data:`PRECISIONS`), of both graphs.
        encoder_threads: inference threads of the encoder (one frame per step, about 1 ms: one thread, as the
            ONNX Runtime backend).

    OpenVINO's own thread pinning (on by default on Linux) is turned off: like the ONNX Runtime runner unpinned
    by default, the runner must share its cores with the robot's other processes, and on the busy 2-core
    development machine the pinned planner was 24 % and 27 % slower in two interleaved runs.
    """

    name = "openvino"
    planner_inputs = PLANNER_INPUTS

    def __init__(self, encoder, planner, threads: int = 2, precision: str = "fp32", encoder_threads: int = 1):
        core = import_openvino().Core()
        self.precision = precision
        enc = compile_graph(core, encoder, encoder_threads, precision)
        plan = compile_graph(core, planner, threads, precision)
        self.planner_inputs = check_planner_inputs([i.get_any_name() for i in plan.inputs], str(planner))
        self.batch = int(plan.input("noise").get_shape()[0])  # candidates exported
        self.encoder, self.planner = enc.create_infer_request(), plan.create_infer_request()
        self._enc_out = [enc.output(n) for n in ENCODER_OUTPUTS]
        self._plan_out = [plan.output(n) for n in PLANNER_OUTPUTS]

    def encode(self, depth: np.ndarray, target: np.ndarray, target_seen: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tokens, feats = [], []
        for i in range(depth.shape[0]):  # the graph is exported for one frame
            feeds = dict(zip(ENCODER_INPUTS, (depth[i], target[i], target_seen[i])))
            out = self.encoder.infer({k: np.ascontiguousarray(v[None, None], np.float32) for k, v in feeds.items()})
            tok, feat = (out[o] for o in self._enc_out)
            tokens.append(tok[0, 0])
            feats.append(feat[0, 0])
        return np.stack(tokens), np.stack(feats)

    def plan(self, inputs: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        feeds = {k: np.ascontiguousarray(inputs[k], np.float32) for k in self.planner_inputs}
        if feeds["noise"].shape[0] != self.batch:
            raise ValueError(
                f"the exported planner takes {self.batch} candidate(s), got {feeds['noise'].shape[0]}: "
                f"export again with runner.candidates={feeds['noise'].shape[0]}"
            )
        out = self.planner.infer(feeds, share_inputs=True)  # outputs are copies: the next run may not overwrite them
        action, waypoints = (out[o] for o in self._plan_out)
        return action, waypoints
