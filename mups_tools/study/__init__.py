"""The learned-policy study's tables and figures, one command with subcommands
(``surge-bench-study SUB`` = ``python -m mups_tools.study SUB``; :mod:`.__main__`):

- ``checkpoints RUN_DIR``: one policy report per checkpoint of a training run (:mod:`.checkpoints`);
- ``policies LABEL=CHECKPOINT.pt|reference ...``: full policy reports side by side (:mod:`.policies`);
- ``apex-budget LABEL=CHECKPOINT.pt|reference ...``: hop timing against the clock's apex budget (:mod:`.apex_budget`);
- ``frontier LABEL=RUN_DIR ...``: every reported checkpoint on two of the bars (:mod:`.frontier`).

They only loop, tabulate and draw: the measurements are the policy report's and the diagnostics'.
A policy is named by a co-design checkpoint file or by ``reference`` (:data:`REFERENCE`).
"""
REFERENCE = "reference"  # the analytic controller (objective/policy=reference), in LABEL=reference
