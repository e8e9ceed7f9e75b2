"""The MUPS hopper's study tools, built on the harness: the evaluate bench, the renderer, policy
training, the policy report and its bars (and the study tables). The harness (``surge_bench``) does
not import them; they import the harness and ``objectives.mups``."""
