# Job logging (Hydra's default, two levels): the run's log file <run dir>/surge_bench.log gets
# everything, per-generation lines included (DEBUG); the console gets INFO and up, so a sweep prints
# a line or two per job, not one per generation. See the generations on the console too:
#   python -m surge_bench hydra.job_logging.handlers.console.level=DEBUG
version: 1
formatters:
  simple:
    format: '[%(asctime)s][%(name)s][%(levelname)s] - %(message)s'
handlers:
  console:
    class: logging.StreamHandler
    formatter: simple
    stream: ext://sys.stdout
    level: INFO
  file:
    class: logging.FileHandler
    formatter: simple
    filename: ${hydra.runtime.output_dir}/${hydra.job.name}.log
    level: DEBUG
root:
  level: INFO
  handlers: [console, file]
loggers:
  surge_bench:
    level: DEBUG
disable_existing_loggers: false
