"""Diagnostics of the MUPS objective beside its physics: simulator fidelity, the hop-success survey,
gait metrics, the apex budget and the spring's curves. The objective does not import them."""
