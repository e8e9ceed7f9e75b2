"""The run-record format's one home (names and columns in docs/records.md): writing
(:mod:`.writing`: generations.csv, population.csv, summary.json), the liveness of a record
(:mod:`.heartbeat`: ``live_status``), a sweep's plan (:mod:`.sweep_plan`: ``load_plan``) and reading
(:mod:`.reading`: ``find_record_dirs``, ``read_summary``, ``read_config``, ``read_csv``, the robust
scores' ``settings_key`` and ``read_scores``). The analysis and the robustness tool read through it.
"""
from surge_bench.records.heartbeat import live_status
from surge_bench.records.reading import (
    GENERATIONS,
    HYDRA_CONFIG,
    LANDSCAPE,
    POPULATION,
    ROBUSTNESS,
    SUMMARY,
    TEXT_COLUMNS,
    CorruptRecord,
    find_record_dirs,
    read_config,
    read_csv,
    read_scores,
    read_summary,
    settings_key,
    summary_or_none,
)
from surge_bench.records.sweep_plan import job_key, load_plan, planned_jobs
from surge_bench.records.writing import (
    EXTRA_COLUMNS,
    TIME_COLUMNS,
    Recorder,
    flat_config,
    fmt,
    now_iso,
    strip_timing,
    write_json,
    write_json_in_place,
)

__all__ = ["GENERATIONS", "HYDRA_CONFIG", "LANDSCAPE", "POPULATION", "ROBUSTNESS", "SUMMARY", "TEXT_COLUMNS", "CorruptRecord",
           "find_record_dirs", "read_config", "read_csv", "read_scores", "read_summary", "settings_key",
           "summary_or_none", "live_status", "job_key", "load_plan", "planned_jobs", "EXTRA_COLUMNS", "TIME_COLUMNS",
           "Recorder", "flat_config", "fmt", "now_iso", "strip_timing", "write_json", "write_json_in_place"]
