# @package hydra.callbacks
# MLflow tracking (pip install -e '.[tracking]'):  python -m surge_bench hydra/callbacks=mlflow ...
# Each job becomes an MLflow run: the flattened config as params, BSF / sigma / eta per generation
# as metrics, the final metrics and the run folder as artifacts. Browse with
#   mlflow ui --backend-store-uri sqlite:///outputs/mlflow.db
defaults:
  - default          # keep the sweep summary line
mlflow:
  _target_: surge_bench.mlflow_callback.MLflowCallback
  tracking_uri: sqlite:///outputs/mlflow.db   # relative to the working directory
  artifact_root: outputs/mlartifacts          # where run folders are copied (not ./mlruns)
  experiment: surge-bench
