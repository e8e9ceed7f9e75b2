"""Objective plugins: design spaces, synthetic landscapes, bbob, and the MuJoCo MUPS v2 hopper (mups/)."""
