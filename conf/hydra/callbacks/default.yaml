# @package hydra.callbacks
# The callbacks of every run: none beyond conf/config.yaml's run_dir_guard (which claims the folder,
# refuses reuse and prints the one summary line of a sweep). hydra/callbacks=mlflow adds MLflow.
{}
