# Main config of `python export.py ckpt=... format=onnx`: the MC-dropout predictor as one file for the car.
# Schema and range checks: bayesdrive.config.ExportConfig.
defaults:
  - export_schema
  - paths: default
  - hydra: default
  - _self_

task_name: export
ckpt: ???            # a trained checkpoint (.ckpt); its run config rebuilds the network
format: onnx         # onnx | torchscript
samples: null        # T inside the graph; null: the checkpoint's mc.samples
opset: 17            # ONNX opset, 7 to 20 (RandomUniformLike / RandomNormalLike exist in every opset)
output: null         # file to write; null: <run dir>/steering_mc.onnx or .pt

hydra:
  run:
    dir: outputs/exports/${now:%Y-%m-%d}/${now:%H-%M-%S-%f}
