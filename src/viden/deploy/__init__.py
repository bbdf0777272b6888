"""Deployment: the policy runner (eager or exported backends), export, bag replay and the ROS 2 node.

Modules: ``settings`` (what the runner needs to know, saved as ``runner.yaml``), ``context`` (context
buffer, detection memory, intermediate goal), ``safety`` (stops and limits), ``backends`` (ONNX Runtime,
numpy only), ``openvino_backend`` (OpenVINO, numpy only), ``torch_backends`` (eager PyTorch, TorchScript, and the
observation backend of the regression baselines), ``graphs`` (the exported modules),
``runner`` (``PolicyRunner``), ``export`` (``deploy.py``), ``replay`` (bags), ``messages`` and ``ros2``.
Nothing here imports Lightning, ``viden.training`` or the training data code; the ONNX and OpenVINO paths of
the runner need no torch either.
"""
